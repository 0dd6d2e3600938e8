# The muscle's equilibrium for the latest pressure and length, in SI units.
# Values are NaN where status says no equilibrium holds (SLACK, NO_EQUILIBRIUM, ...).
# FIBRE_LIMIT: exact values, or NaN where the length alone over-stretches the fibres.

# status codes (the same as sfm_core.Status)
uint8 OK=0
uint8 SLACK=1
uint8 NO_PULL=2
uint8 STRAIN_LIMIT=3
uint8 NO_EQUILIBRIUM=4
uint8 UNREACHABLE=5
uint8 NOT_CONVERGED=6
uint8 INVALID_INPUT=7
uint8 FIBRE_LIMIT=8

std_msgs/Header header      # stamp: time of the newest input
float64 pressure            # gauge pressure p used [Pa]
float64 length              # length l used [m]
float64 contraction         # (l0 - l) / l0 [1]
float64 force               # pulling force F [N]
float64 fibre_tension       # tension T in each fibre [N]
float64 fibre_length        # fibre length lf [m]
float64 phi                 # half-angle of the wall's arc [rad]; 0: the straight tube
float64 curvature_radius    # radius R of the wall's arc [m]; inf: the straight tube
float64 max_radius          # radius of the widest section [m]
float64 max_strain          # hoop strain of the rubber there [1] (4.5 = 450 %)
float64 fibre_strain        # strain of the fibres T / (Ef Af) [1] (0.02 = 2 %)
float64 volume              # the chamber's volume [m^3]
uint8 status                # one of the codes above
string status_label         # its name: ok, slack, no_pull, ...
string branch               # straight (phi = 0: stretched, below the bulging pressure,
                            # the fibres pull through the straight wall), bulged, or
                            # empty where no equilibrium holds
