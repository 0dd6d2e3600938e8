# A small arm for the group node: six prototype muscles (config/prototype.yaml) in three
# antagonistic joints on pulleys, served by one node (ros2 launch sfm_muscle
# group.launch.py). SI units; angles in rad, positive in flexion. Each listed muscle and
# joint gives every parameter under its name; a joint names its flexor and extensor.
# The core reads it without ROS (sfm_core.group.load_group).
/**/group_node:
  ros__parameters:
    muscles: [shoulder_flexor, shoulder_extensor, elbow_flexor, elbow_extensor, wrist_flexor, wrist_extensor]
    joints: [shoulder, elbow, wrist]
    shoulder_flexor:
      initial_length: 0.100          # l0 [m]
      chamber_radius: 0.006          # ri [m]
      end_cap_radius: 0.007          # r0 [m]
      wall_thickness: 0.00033        # s [m]      estimate
      rubber_youngs_modulus: 1.2e+6  # E [Pa]     estimate
      fibre_count: 12                # N [1]      estimate
      fibre_youngs_modulus: 7.0e+10  # Ef [Pa]    estimate
      fibre_area: 2.0e-7             # Af [m^2]   estimate
      max_strain: 4.5                # admissible hoop strain, ratio [1]
      max_fibre_strain: 0.02         # admissible fibre strain, ratio [1]
    shoulder_extensor:
      initial_length: 0.100          # l0 [m]
      chamber_radius: 0.006          # ri [m]
      end_cap_radius: 0.007          # r0 [m]
      wall_thickness: 0.00033        # s [m]      estimate
      rubber_youngs_modulus: 1.2e+6  # E [Pa]     estimate
      fibre_count: 12                # N [1]      estimate
      fibre_youngs_modulus: 7.0e+10  # Ef [Pa]    estimate
      fibre_area: 2.0e-7             # Af [m^2]   estimate
      max_strain: 4.5                # admissible hoop strain, ratio [1]
      max_fibre_strain: 0.02         # admissible fibre strain, ratio [1]
    elbow_flexor:
      initial_length: 0.100          # l0 [m]
      chamber_radius: 0.006          # ri [m]
      end_cap_radius: 0.007          # r0 [m]
      wall_thickness: 0.00033        # s [m]      estimate
      rubber_youngs_modulus: 1.2e+6  # E [Pa]     estimate
      fibre_count: 12                # N [1]      estimate
      fibre_youngs_modulus: 7.0e+10  # Ef [Pa]    estimate
      fibre_area: 2.0e-7             # Af [m^2]   estimate
      max_strain: 4.5                # admissible hoop strain, ratio [1]
      max_fibre_strain: 0.02         # admissible fibre strain, ratio [1]
    elbow_extensor:
      initial_length: 0.100          # l0 [m]
      chamber_radius: 0.006          # ri [m]
      end_cap_radius: 0.007          # r0 [m]
      wall_thickness: 0.00033        # s [m]      estimate
      rubber_youngs_modulus: 1.2e+6  # E [Pa]     estimate
      fibre_count: 12                # N [1]      estimate
      fibre_youngs_modulus: 7.0e+10  # Ef [Pa]    estimate
      fibre_area: 2.0e-7             # Af [m^2]   estimate
      max_strain: 4.5                # admissible hoop strain, ratio [1]
      max_fibre_strain: 0.02         # admissible fibre strain, ratio [1]
    wrist_flexor:
      initial_length: 0.100          # l0 [m]
      chamber_radius: 0.006          # ri [m]
      end_cap_radius: 0.007          # r0 [m]
      wall_thickness: 0.00033        # s [m]      estimate
      rubber_youngs_modulus: 1.2e+6  # E [Pa]     estimate
      fibre_count: 12                # N [1]      estimate
      fibre_youngs_modulus: 7.0e+10  # Ef [Pa]    estimate
      fibre_area: 2.0e-7             # Af [m^2]   estimate
      max_strain: 4.5                # admissible hoop strain, ratio [1]
      max_fibre_strain: 0.02         # admissible fibre strain, ratio [1]
    wrist_extensor:
      initial_length: 0.100          # l0 [m]
      chamber_radius: 0.006          # ri [m]
      end_cap_radius: 0.007          # r0 [m]
      wall_thickness: 0.00033        # s [m]      estimate
      rubber_youngs_modulus: 1.2e+6  # E [Pa]     estimate
      fibre_count: 12                # N [1]      estimate
      fibre_youngs_modulus: 7.0e+10  # Ef [Pa]    estimate
      fibre_area: 2.0e-7             # Af [m^2]   estimate
      max_strain: 4.5                # admissible hoop strain, ratio [1]
      max_fibre_strain: 0.02         # admissible fibre strain, ratio [1]
    shoulder:
      flexor: shoulder_flexor
      extensor: shoulder_extensor
      pulley_radius: 0.02            # r [m]
      flexor_length: 0.09            # L1 [m], at angle 0
      extensor_length: 0.09          # L2 [m]
      min_angle: -0.5                # [rad]
      max_angle: 0.5                 # [rad]
      max_pressure: 4.0e+5           # [Pa] gauge
    elbow:
      flexor: elbow_flexor
      extensor: elbow_extensor
      pulley_radius: 0.02            # r [m]
      flexor_length: 0.09            # L1 [m], at angle 0
      extensor_length: 0.09          # L2 [m]
      min_angle: -0.5                # [rad]
      max_angle: 0.5                 # [rad]
      max_pressure: 4.0e+5           # [Pa] gauge
    wrist:
      flexor: wrist_flexor
      extensor: wrist_extensor
      pulley_radius: 0.015            # r [m]
      flexor_length: 0.09            # L1 [m], at angle 0
      extensor_length: 0.09          # L2 [m]
      min_angle: -0.5                # [rad]
      max_angle: 0.5                 # [rad]
      max_pressure: 4.0e+5           # [Pa] gauge
