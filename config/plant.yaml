# The simulated muscle: the prototype (config/prototype.yaml) on a pressure regulator,
# held at 95 mm (5 % contracted) as on a test bench. SI units; pressures gauge. The
# plant node reads it (ros2 launch sfm_muscle plant.launch.py), as do `sfm simulate`
# and `sfm feedforward` (sfm_core.plant.load_plant).
/**/plant_node:
  ros__parameters:
    muscle_file: ''                 # the muscle's parameter file; '' for the prototype
    valve: regulator                # regulator (pressure_command) or flow (valve_command)
    valve_conductance: 4.0e-9       # C [m^3/(s Pa)], ISO 6358-1: a small proportional valve
    valve_critical_ratio: 0.3       # b [1]
    valve_subsonic_index: 0.5       # m [1]
    supply_pressure: 6.0e+5         # [Pa] gauge
    regulator_time_constant: 0.02   # [s]
    load: isometric                 # isometric, or mass (hanging, with spring and damper)
    length: 0.095                   # the isometric length [m]
    mass: 2.0                       # [kg]           (load: mass)
    damping: 50.0                   # [N s/m]        (load: mass)
    spring_stiffness: 0.0           # [N/m]          (load: mass)
    spring_length: 0.0              # [m]            (load: mass)
    temperature: 293.15             # [K]
    polytropic_exponent: 1.2        # n [1]: 1 isothermal ... 1.4 adiabatic (the volume's)
    initial_pressure: 0.0           # [Pa] gauge, at the start
    dead_volume: 0.0                # [m^3] fittings and end caps (0: none)
    spool_time_constant: 0.0        # [s] the flow valve's spool lag (0: none; valve: flow)
    tube_length: 0.0                # [m] the supply tube, valve to muscle (0: none)
    tube_bore: 4.0e-3               # [m] its inner diameter          (tube_length > 0)
    heat_exchange: one              # one (polytropic_exponent), or three (the two below)
    charging_exponent: 1.4          # n of the air flowing in    (heat_exchange: three)
    discharging_exponent: 1.0       # n of the air flowing out   (heat_exchange: three)
    publish_rate: 1000.0            # [Hz]: sensor messages and integration steps
