"""The plant node with a supply tube.

A bad tube is refused among test_plant_node.py's bad parameters.
"""

from sensor_msgs.msg import FluidPressure

from rostest_support import AMBIENT, CONFIG, EXECUTABLE, NodeProcess

PLANT = [str(EXECUTABLE.with_name('plant_node'))]
PLANT_FILE = CONFIG.with_name('plant.yaml')


def test_the_plant_node_fills_through_its_supply_tube(ros_context, probe):
    # 1 m of 4 mm tube between the regulator and the muscle: the node starts with it and
    # fills the chamber to the set-point, where the tube leaves the statics unchanged
    node = NodeProcess('/tube', '-p', 'tube_length:=1.0', '-p', 'tube_bore:=0.004',
                       params_file=PLANT_FILE, command=PLANT)
    try:
        pressures = probe.collect(FluidPressure, '/tube/pressure')
        command = probe.connected(probe.create_publisher(
            FluidPressure, '/tube/pressure_command', 10), 'the plant subscribed')
        # (within 1 Pa: the line's last ringing is lightly damped, 0.04 Pa seen in 1.5 s)
        probe.wait_for(lambda: pressures and abs(pressures[-1].fluid_pressure - AMBIENT
                                                 - 2e5) < 1.0, 'the chamber at 2 bar',
                       again=lambda: command.publish(FluidPressure(
                           fluid_pressure=AMBIENT + 2e5)))
    finally:
        code, output = node.stop()
    assert code == 0, output
