# The straight-fibres muscle prototype of the seed paper, as a ROS 2 parameter file.
# SI units throughout. This file is the one source of default parameters: the node, the
# `sfm` CLI and the core library all load it.
#
# Geometry is the paper's (l0 = 100 mm, ri = 6 mm, r0 = 7 mm). The paper does not publish
# the materials: rubber_youngs_modulus, wall_thickness, fibre_count, fibre_youngs_modulus,
# fibre_area and max_strain below are ESTIMATES, to be calibrated on your own muscle
# before the node's feed-forward is trusted. (max_strain 4.5 = the 450 % the paper quotes.)
/**/muscle_node:       # the wildcard: rcl applies it to the node in any namespace
  ros__parameters:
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
