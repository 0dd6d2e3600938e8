# The prototype antagonistic joint: two prototype muscles (config/prototype.yaml) on a
# 20 mm pulley, each 90 mm long (10 % contracted) at angle 0. Over +-30 degrees each
# goes from 20.5 % contraction to 0.47 % stretch. Past +-0.5 rad (28.6 degrees) one is
# longer than its rest length l0 and its taut fibres pull at 0 Pa (the straight tube,
# N Ef Af (l / l0 - 1): 793 N, 15.86 N m, at the range's ends), a stiff passive stop of
# r^2 N Ef Af / l0 = 672 N m/rad; at the stretched end, pressures above about 2.5 bar
# take the fibres past their 2 % limit (fibre_limit).
# SI units; angles in rad (positive in flexion). The core reads it without ROS
# (sfm_core.joint.load_joint); the nested sections are ROS parameters flexor.* and
# extensor.* of a joint node.
/**/joint_node:
  ros__parameters:
    pulley_radius: 0.02            # r [m]
    flexor_length: 0.09            # L1 [m], the flexor's length at angle 0
    extensor_length: 0.09          # L2 [m]
    min_angle: -0.5235987755982988 # [rad], -30 degrees
    max_angle: 0.5235987755982988  # [rad], +30 degrees
    max_pressure: 4.0e+5           # the supply's bound [Pa], gauge
    flexor:
      initial_length: 0.100          # l0 [m]
      chamber_radius: 0.006          # ri [m]
      end_cap_radius: 0.007          # r0 [m]
      wall_thickness: 0.00033        # s [m]      estimate
      rubber_youngs_modulus: 1.2e+6  # E [Pa]     estimate
      fibre_count: 12                # N [1]      estimate
      fibre_youngs_modulus: 7.0e+10  # Ef [Pa]    estimate
      fibre_area: 2.0e-7             # Af [m^2]   estimate
      max_strain: 4.5                # admissible hoop strain, ratio [1]
      max_fibre_strain: 0.02         # admissible fibre strain, ratio [1] (aramid, glass)
    extensor:
      initial_length: 0.100          # l0 [m]
      chamber_radius: 0.006          # ri [m]
      end_cap_radius: 0.007          # r0 [m]
      wall_thickness: 0.00033        # s [m]      estimate
      rubber_youngs_modulus: 1.2e+6  # E [Pa]     estimate
      fibre_count: 12                # N [1]      estimate
      fibre_youngs_modulus: 7.0e+10  # Ef [Pa]    estimate
      fibre_area: 2.0e-7             # Af [m^2]   estimate
      max_strain: 4.5                # admissible hoop strain, ratio [1]
      max_fibre_strain: 0.02         # admissible fibre strain, ratio [1] (aramid, glass)
