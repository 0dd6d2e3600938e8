"""The plant node's load cell on measured_force, with seeded noise, and sfm-ros record."""

import json
import signal
import statistics
import subprocess
import sys

import numpy as np
import pytest
from sensor_msgs.msg import FluidPressure
from std_msgs.msg import Float64

from sfm_core import load_parameters, solve_force
from sfm_core.design.recording import RecordingOptions, quasi_static_windows, read_series
from rostest_support import AMBIENT, CONFIG, EXECUTABLE, NodeProcess, ros2cli_build_result

PLANT = [str(EXECUTABLE.with_name('plant_node'))]


@pytest.fixture
def noisy_plant(ros_context):
    """The plant of config/plant.yaml (95 mm, isometric) with a load cell of 1 % noise."""
    node = NodeProcess('/cell', '-p', 'load_cell_noise:=0.01',
                       params_file=CONFIG.with_name('plant.yaml'), command=PLANT)
    yield node
    code, output = node.stop()
    assert code == 0, f'plant_node exited with {code}:\n{output}'


@pytest.fixture
def recorded_plant(ros_context):
    """As ``noisy_plant`` at 200 Hz: a rate a loaded machine keeps pace with.

    At 1 kHz, beside a load of 15, the plant paused for longer than the windows' 0.1 s
    rate span, and a 1.5 s recording held no quiet 0.5 s: the recorder and the fit are
    what the tests of a recording judge, not the plant's pace (test_plant_pace's).
    """
    # not beside a clean clone's background build of the ros2 CLI (conftest.py), which
    # took both cores from a recording in a CI run: 889 messages of 1200, 18 forces
    # unmatched of 278, where 5 % may be
    ros2cli_build_result()
    node = NodeProcess('/cell', '-p', 'load_cell_noise:=0.01', '-p', 'publish_rate:=200.0',
                       params_file=CONFIG.with_name('plant.yaml'), command=PLANT)
    yield node
    code, output = node.stop()
    assert code == 0, f'plant_node exited with {code}:\n{output}'


def test_the_load_cell_reads_the_static_pull_with_its_noise(noisy_plant, probe):
    forces = probe.collect(Float64, '/cell/measured_force')
    pressures = probe.collect(FluidPressure, '/cell/pressure')
    command = probe.connected(probe.create_publisher(FluidPressure, '/cell/pressure_command',
                                                     10), 'the plant subscribed')
    probe.wait_for(lambda: pressures and abs(pressures[-1].fluid_pressure - AMBIENT - 2e5)
                   < 1e-3, 'the chamber at 2 bar',
                   again=lambda: command.publish(FluidPressure(fluid_pressure=AMBIENT + 2e5)))
    forces.clear()
    probe.wait_for(lambda: len(forces) >= 500, '500 load cell readings at 2 bar')
    pull = solve_force(load_parameters(), 2e5, 0.095).force
    shares = [m.data / pull - 1.0 for m in forces[:500]]
    # 500 readings of 1 % noise: their mean within 0.2 %, their spread within 0.8-1.2 %
    assert abs(statistics.fmean(shares)) < 0.002
    assert 0.008 < statistics.stdev(shares) < 0.012


def test_sfm_ros_record_writes_a_recording_sfm_fit_reads(recorded_plant, probe, tmp_path):
    pressures = probe.collect(FluidPressure, '/cell/pressure')
    command = probe.connected(probe.create_publisher(FluidPressure, '/cell/pressure_command',
                                                     10), 'the plant subscribed')
    probe.wait_for(lambda: pressures and abs(pressures[-1].fluid_pressure - AMBIENT - 2e5)
                   < 1e-3, 'the chamber at 2 bar',
                   again=lambda: command.publish(FluidPressure(fluid_pressure=AMBIENT + 2e5)))
    out = tmp_path / 'rig.mcap'
    done = subprocess.run([sys.executable, '-m', 'sfm_ros.client', '--namespace', '/cell',
                           'record', '--seconds', '2', '--out', str(out)],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)['messages'] > 300
    options = RecordingOptions(pressure_topic='/cell/pressure', length_topic='/cell/length',
                               force_topic='/cell/measured_force', quiet_time=0.5)
    series = read_series(out, options)
    assert series.unmatched < 0.05 * series.force.size
    np.testing.assert_allclose(series.pressure, 2e5, atol=1e-3)
    np.testing.assert_array_equal(series.length, 0.095)
    # one level held: one quasi-static window, too few for the fit's two parameters
    windows = quasi_static_windows(series, options)
    assert windows.pressure.size == 1
    pull = solve_force(load_parameters(), 2e5, 0.095).force
    assert windows.force[0] == pytest.approx(pull, rel=0.003)
    assert windows.force_spread[0] == pytest.approx(0.01 * pull, rel=0.25)
    refused = subprocess.run([sys.executable, '-m', 'sfm_core.cli', 'fit', '--bag', str(out),
                              '--pressure-topic', '/cell/pressure', '--length-topic',
                              '/cell/length', '--force-topic', '/cell/measured_force',
                              '--quiet-time', '0.5'], capture_output=True, text=True,
                             timeout=120)
    assert refused.returncode == 2 and 'need at least 3' in refused.stderr


def test_sfm_ros_record_stopped_early_leaves_a_whole_file(recorded_plant, probe, tmp_path):
    pressures = probe.collect(FluidPressure, '/cell/pressure')
    out = tmp_path / 'early.mcap'
    recorder = subprocess.Popen([sys.executable, '-m', 'sfm_ros.client', '--namespace',
                                 '/cell', 'record', '--seconds', '600', '--out', str(out)],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        # it says when it records (the rig found); Ctrl-C then ends it, not the 600 s
        said = recorder.stderr.readline()
        assert said.startswith('sfm-ros: recording /cell/pressure, /cell/length, '
                               '/cell/measured_force into'), said
        pressures.clear()
        probe.wait_for(lambda: len(pressures) >= 200, '200 pressures the recorder had too')
        recorder.send_signal(signal.SIGINT)
        stdout, stderr = recorder.communicate(timeout=60)
    finally:
        recorder.kill()
    assert recorder.returncode == 0, stderr
    line = json.loads(stdout)
    assert line['out'] == str(out) and 0 < line['seconds'] < 600
    # the file is whole: its index read, each topic's messages in it
    series = read_series(out, RecordingOptions(pressure_topic='/cell/pressure',
                                               length_topic='/cell/length',
                                               force_topic='/cell/measured_force'))
    assert series.messages == line['messages'] and series.force.size > 0
