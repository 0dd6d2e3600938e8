"""Calibration from the rig's own recording: MCAP bags in, parameters with held-out errors out.

The recordings are written here by :func:`write_recording` (its CDR bytes held to
mcap_ros2's encoder) with the real ROS 2 message definitions, from a simulated rig
(:mod:`sfm_core.plant`): a pressure staircase up and down on a hidden muscle off the
prototype by up to 20 % in E s and Ef Af, lifting a mass against a spring, sampled at 1 kHz
for 60 s, with 1 % noise on the load cell's force.
"""

import functools
import json

import numpy as np
import pytest
import yaml
import zstandard

from sfm_core import load_parameters
from sfm_core.cli import main
from sfm_core.design import (Measurements, calibrate, error_figures, held_out_error,
                             pressure_levels)
from sfm_core.design import recording
from sfm_core.design.recording import (FLOAT_TYPE, MESSAGE_DEFINITIONS, PRESSURE_TYPE,
                                       WRENCH_TYPE, RecordingOptions, quasi_static_windows,
                                       read_series, read_windows, write_recording)
from sfm_core.plant import HangingMass, Plant, Regulator, conductance, simulate
from sfm_core.plant.simulation import Profile
from sfm_core.solve import solve_force

#: The staircase: 0.4 to 3.2 bar in steps of 0.4 bar and back, 4 s a level (60 s).
LEVELS = [0.4e5 * k for k in range(1, 9)] + [0.4e5 * k for k in range(7, 0, -1)]
HOLD = 4.0


@functools.lru_cache(maxsize=None)
def rig(seed: int, hold: float = HOLD):
    """The hidden muscle and its recording's samples: time, pressure, length, force.

    ``hold`` [s]: each level's time (the staircase lasts 15 of them).
    """
    rng = np.random.default_rng(seed)
    prototype = load_parameters()
    rubber, fibre = rng.uniform(0.8, 1.2, 2)
    hidden = prototype.replace(rubber_youngs_modulus=rubber * prototype.rubber_youngs_modulus,
                               fibre_area=fibre * prototype.fibre_area)
    # 10 kg against a spring relaxed at l0: the load grows as the muscle shortens, so
    # each pressure level holds it at another length
    plant = Plant(Regulator(conductance(4e-9, 0.3, 0.5), 0.02),
                  HangingMass(10.0, damping=2000.0, spring_stiffness=1e5, spring_length=0.1),
                  hidden)
    profile = Profile(lambda t: [LEVELS[min(int(t // hold), len(LEVELS) - 1)]],
                      breaks=[hold * k for k in range(1, len(LEVELS))])
    trace = simulate(plant, profile, hold * len(LEVELS), rate=1000.0, method='fixed')
    assert trace.ended == 0, trace.message
    force = trace.force[:, 0] * (1.0 + 0.01 * rng.standard_normal(trace.time.size))
    return hidden, trace.time, trace.pressure[:, 0], trace.length[:, 0], force


def products(params):
    return np.array([params.rubber_youngs_modulus * params.wall_thickness,
                     params.fibre_stiffness])


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    """Seed 0's recording, written once."""
    path = tmp_path_factory.mktemp('bag') / 'rig.mcap'
    _, *samples = rig(0)
    write_recording(path, *samples)
    return path


def test_twenty_hidden_muscles_are_found_within_two_standard_errors(prototype):
    # each level held 1.5 s (22.5 s a recording, where seed 0's has 4 s): a window is
    # the last 1 s quiet (RecordingOptions.quiet_time) or more, and the standard errors
    # follow the samples. The samples go to the windows as read_series aligns them (one
    # clock, nothing unmatched), not through a file: the file's round trip is seed 0's
    # (the bag fixture's tests), and it was a third of this test's 23 s
    inside = 0
    for seed in range(20):
        hidden, time, pressure, length, force = rig(seed, hold=1.5)
        series = recording.Series(time, pressure, length, force, 0, 3 * time.size)
        windows = quasi_static_windows(series)
        assert windows.pressure.size == len(LEVELS)
        fit = calibrate(prototype, windows.measurements(), errors=windows.force_errors())
        z = np.abs(np.array([fit.rubber_stiffness, fit.fibre_stiffness]) - products(hidden)) / (
            np.array([fit.rubber_stiffness_std, fit.fibre_stiffness_std]))
        inside += bool(np.all(z <= 2.0))
    assert inside >= 18


def test_the_windows_are_the_staircase_levels_in_order_with_their_branches(bag):
    series, windows = read_windows(bag)
    assert series.messages == 3 * 60001 and series.unmatched == 0
    # the file holds the samples as they were simulated (the twenty muscles' test goes
    # from the samples to the windows without one)
    _, *samples = rig(0)
    for read, written in zip(series[:4], samples):
        np.testing.assert_allclose(read, written, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(windows.pressure, LEVELS, rtol=1e-5)
    assert list(windows.inflation) == [True] * 8 + [False] * 7
    # each window inside its level's hold, after the step settled, and most of it
    assert np.all(windows.start >= HOLD * np.arange(15)) and np.all(
        windows.end <= HOLD * np.arange(1, 16))
    assert np.all(windows.end - windows.start > 0.8 * HOLD)
    # a window's force spread is the load cell's 1 % noise
    np.testing.assert_allclose(windows.force_spread / windows.force, 0.01, rtol=0.1)
    # the rubber has no hysteresis in the simulated rig: the branches meet
    gap = recording.hysteresis(windows)
    assert gap.pressure.size == 7 and gap.gap_share < 0.1


def test_a_window_is_the_static_model_at_its_pressure_and_length(bag):
    hidden = rig(0)[0]
    _, windows = read_windows(bag)
    model = solve_force(hidden, windows.pressure, windows.length).force
    # the noise of 1 % over some 3,700 samples a window: 0.02 % of the mean
    np.testing.assert_allclose(windows.force, model, rtol=1e-3)


def test_the_windows_errors_set_the_standard_errors_never_below_the_scatter(bag, prototype):
    _, windows = read_windows(bag)
    data, errors = windows.measurements(), windows.force_errors()
    np.testing.assert_allclose(errors, windows.force_spread / np.sqrt(windows.samples))
    plain = calibrate(prototype, data)
    known = calibrate(prototype, data, errors=errors)
    assert known.rubber_stiffness == plain.rubber_stiffness      # the same estimates
    assert known.fibre_stiffness == plain.fibre_stiffness
    # errors twice as large: standard errors twice as large (the residuals scatter less)
    doubled = calibrate(prototype, data, errors=2 * errors)
    assert doubled.rubber_stiffness_std == pytest.approx(2 * known.rubber_stiffness_std,
                                                         rel=1e-6)
    # errors far below the scatter: the Birge ratio brings them up to the residuals'
    tiny = calibrate(prototype, data, errors=1e-6 * errors)
    assert tiny.rubber_stiffness_std == pytest.approx(plain.rubber_stiffness_std, rel=0.3)
    for bad in (errors[:-1], -errors, np.full(errors.size, np.nan)):
        with pytest.raises(ValueError, match='errors: expected 15 finite values > 0 N'):
            calibrate(prototype, data, errors=bad)


def test_held_out_prediction_leaves_each_pressure_level_out(bag, prototype):
    data = read_windows(bag)[1].measurements()
    held = held_out_error(prototype, data)
    assert held.scheme == 'leave-one-pressure-level-out' and held.folds == 8
    assert held.failed == 0
    # one fold by hand: the fit without 1.2 bar predicts the 1.2 bar rows
    level = np.isclose(data.pressure, 1.2e5, rtol=1e-3)
    fit = calibrate(prototype, Measurements(data.pressure[~level], data.length[~level],
                                            data.force[~level]))
    expected = solve_force(fit.params, data.pressure[level], data.length[level]).force
    np.testing.assert_allclose(held.predicted[level], expected, rtol=1e-9)
    np.testing.assert_allclose(held.errors, held.predicted - data.force)
    assert held.max_error == pytest.approx(
        100 * np.max(np.abs(held.errors)) / np.max(data.force))
    assert 0 < held.rms_error <= held.max_error < 0.5


def test_held_out_error_sees_a_model_the_data_do_not_follow(prototype):
    # forces that grow faster with pressure than the model can: the fit spreads the
    # misfit over every level, a level left out is predicted worse than fitted
    pressure = np.repeat(np.linspace(0.5e5, 3e5, 6), 3)
    length = np.tile([0.1, 0.097, 0.094], 6)
    truth = solve_force(prototype, pressure, length).force * (1 + 0.3 * (pressure / 3e5) ** 2)
    data = Measurements(pressure, length, truth)
    fit = calibrate(prototype, data)
    held = held_out_error(prototype, data)
    # (a held-out error that were the fit's own residuals would equal them)
    fitted_max, fitted_rms = error_figures(fit.residuals, truth)
    assert held.max_error > fitted_max > 1.0 and held.rms_error > fitted_rms
    kfold = held_out_error(prototype, data, folds=3)
    assert kfold.scheme == 'k-fold' and kfold.folds == 3 and kfold.failed == 0


def test_held_out_error_refuses_folds_it_cannot_make(prototype):
    data = Measurements(np.array([1e5, 2e5, 3e5]), np.full(3, 0.1), np.array([1e3, 2e3, 3e3]))
    with pytest.raises(ValueError, match='folds = 1'):
        held_out_error(prototype, data, folds=1)
    with pytest.raises(ValueError, match='folds = 4'):
        held_out_error(prototype, data, folds=4)


def test_pressure_levels_group_nearby_pressures():
    levels = pressure_levels(np.array([3e5, 1e5, 1.001e5, 2e5, 2.9995e5]))
    assert list(levels) == [2, 0, 0, 1, 2]


def test_the_reader_gives_back_what_was_written(tmp_path):
    rng = np.random.default_rng(3)
    time = np.arange(500) / 100.0
    pressure, length, force = rng.uniform(1e4, 3e5, 500), rng.uniform(0.08, 0.1, 500), \
        rng.uniform(1, 1e3, 500)
    for options, kind in ((RecordingOptions(), FLOAT_TYPE),
                          (RecordingOptions(force_axis='-y', pressure_reference='gauge',
                                            force_topic='/rig/wrench'), WRENCH_TYPE),
                          (RecordingOptions(ambient_pressure=9.5e4), FLOAT_TYPE)):
        path = tmp_path / 'round.mcap'
        assert write_recording(path, time, pressure, length, force, options, kind) == 1500
        series = read_series(path, options)
        np.testing.assert_allclose(series.time, time, atol=1e-9)
        np.testing.assert_allclose(series.pressure, pressure, rtol=1e-12)
        np.testing.assert_array_equal(series.length, length)
        np.testing.assert_array_equal(series.force, force)


def test_the_written_bytes_are_mcap_ros2s_encoding_of_the_same_messages(tmp_path):
    # write_recording packs the CDR itself (its three types are a header and float64s);
    # mcap_ros2's generic encoder, from the same definitions, is the reference
    from mcap.reader import make_reader
    from mcap_ros2.writer import Writer

    rng = np.random.default_rng(5)
    time = np.sort(rng.uniform(0, 3, 40))
    pressure, length, force = rng.uniform(-9e4, 5e5, (3, 40))
    for options, kind in ((RecordingOptions(), FLOAT_TYPE),
                          (RecordingOptions(force_axis='-y', pressure_reference='gauge'),
                           WRENCH_TYPE)):
        ours, theirs = tmp_path / 'ours.mcap', tmp_path / 'theirs.mcap'
        write_recording(ours, time, pressure, length, force, options, kind)
        reading = pressure + (options.ambient_pressure
                              if options.pressure_reference == 'absolute' else 0.0)
        with open(theirs, 'wb') as stream:
            writer = Writer(stream)
            kinds = {'pressure': PRESSURE_TYPE, 'length': FLOAT_TYPE, 'force': kind}
            schemas = {role: writer.register_msgdef(kinds[role],
                                                    MESSAGE_DEFINITIONS[kinds[role]])
                       for role in kinds}
            for k, stamp in enumerate((1_700_000_000 * 10**9
                                       + np.round(time * 1e9).astype(np.int64)).tolist()):
                header = {'stamp': {'sec': stamp // 10**9, 'nanosec': stamp % 10**9},
                          'frame_id': 'muscle'}
                wrench = {'force': {'x': 0.0, 'y': -force[k], 'z': 0.0},
                          'torque': {'x': 0.0, 'y': 0.0, 'z': 0.0}}
                fields = {'pressure': {'header': header, 'fluid_pressure': reading[k],
                                       'variance': 0.0},
                          'length': {'data': length[k]},
                          'force': {'data': force[k]} if kind == FLOAT_TYPE
                          else {'header': header, 'wrench': wrench}}
                for role, topic in options.topics().items():
                    writer.write_message(topic, schemas[role], fields[role], log_time=stamp,
                                         publish_time=stamp)
            writer.finish()

        def messages(path):
            with open(path, 'rb') as stream:
                return [(channel.topic, schema.name, message.log_time, message.data)
                        for schema, channel, message in make_reader(stream).iter_messages()]
        assert messages(ours) == messages(theirs) and len(messages(ours)) == 120


def test_a_wrench_read_along_another_axis_is_not_the_force(tmp_path):
    time = np.arange(10) / 100.0
    path = tmp_path / 'w.mcap'
    write_recording(path, time, np.full(10, 1e5), np.full(10, 0.1), np.full(10, 50.0),
                    RecordingOptions(force_axis='z'), WRENCH_TYPE)
    assert np.all(read_series(path, RecordingOptions(force_axis='x')).force == 0.0)
    assert np.all(read_series(path, RecordingOptions(force_axis='-z')).force == -50.0)


def test_force_samples_take_the_nearest_pressure_within_the_tolerance(tmp_path):
    # the length and the pressure come 2 ms after each force sample; the last force
    # sample has none within 5 ms
    time = np.arange(100) / 100.0
    path = tmp_path / 'shift.mcap'
    options = RecordingOptions()
    write_recording(path, time + 0.002, 1e5 + 1e3 * time, 0.1 - 0.01 * time, time, options,
                    topics=('pressure', 'length'))
    extra = tmp_path / 'force.mcap'
    write_recording(extra, np.append(time, 1.5), 0 * np.append(time, 1.5),
                    0 * np.append(time, 1.5), np.append(time, 1.5), options,
                    topics=('force',))
    folder = tmp_path / 'rosbag'
    folder.mkdir()
    path.rename(folder / 'rosbag_0.mcap')
    extra.rename(folder / 'rosbag_1.mcap')
    (folder / 'metadata.yaml').write_text(yaml.safe_dump({'rosbag2_bagfile_information': {
        'version': 9, 'storage_identifier': 'mcap',
        'relative_file_paths': ['rosbag_0.mcap', 'rosbag_1.mcap']}}))
    series = read_series(folder, options)
    assert series.unmatched == 1
    np.testing.assert_allclose(series.force, time)
    np.testing.assert_allclose(series.pressure, 1e5 + 1e3 * time)
    tight = read_series(folder, RecordingOptions(tolerance=0.003))
    assert tight.unmatched == 1
    with pytest.raises(ValueError, match='no force sample has a pressure and a length '
                                         'within 0.001 s'):
        read_series(folder, RecordingOptions(tolerance=0.001))


def test_windows_need_the_rates_below_their_thresholds_for_the_quiet_time():
    # 1 bar for 2 s, a ramp to 2 bar over 1 s, 2 bar for 0.8 s, a ramp to 3 bar, 3 bar
    time = np.arange(0, 6.3, 0.001)
    pressure = np.interp(time, [0, 2, 3, 3.8, 4.8, 6.3], [1e5, 1e5, 2e5, 2e5, 3e5, 3e5])
    series = recording.Series(time, pressure, np.full(time.size, 0.1), pressure / 100, 0,
                              3 * time.size)
    windows = quasi_static_windows(series, RecordingOptions())
    np.testing.assert_allclose(windows.pressure, [1e5, 3e5], rtol=1e-3)
    # from half a span after the start (0.05 s) to where the ramp's share of the mean
    # after a sample makes a rate of 2e3 Pa/s: 2e7 Pa/s^3 (0.05 s - d)^2 at d = 40 ms
    # before the ramp; the last one from 40 ms after the ramp to half a span before the end
    assert windows.samples.tolist() == pytest.approx([1911, 1411], abs=2)
    np.testing.assert_allclose(windows.start, [0.05, 4.84], atol=1.5e-3)
    np.testing.assert_allclose(windows.end, [1.96, 6.25], atol=1.5e-3)
    shorter = quasi_static_windows(series, RecordingOptions(quiet_time=0.5))
    np.testing.assert_allclose(shorter.pressure, [1e5, 2e5, 3e5], rtol=1e-3)
    with pytest.raises(ValueError, match='no quasi-static window'):
        quasi_static_windows(series, RecordingOptions(quiet_time=3.0))
    # the ramps are 1e5 Pa/s: a threshold above it takes the whole recording as one
    assert quasi_static_windows(series, RecordingOptions(pressure_rate=2e5)).samples.size == 1


# -- rosbag2 folders ------------------------------------------------------------------------

def compress_messages(path):
    """Rewrite an MCAP file with each message's data one zstd frame (rosbag2's MESSAGE)."""
    from mcap.reader import make_reader
    from mcap.writer import Writer
    with path.open('rb') as stream:
        items = list(make_reader(stream).iter_messages(log_time_order=False))
    squeeze = zstandard.ZstdCompressor()
    with path.open('wb') as stream:
        writer, channels = Writer(stream), {}
        writer.start(profile='ros2', library='rosbag2 (test)')
        for schema, channel, message in items:
            if channel.id not in channels:
                schema_id = writer.register_schema(schema.name, schema.encoding, schema.data)
                channels[channel.id] = writer.register_channel(
                    channel.topic, channel.message_encoding, schema_id)
            writer.add_message(channels[channel.id], message.log_time,
                               squeeze.compress(message.data), message.publish_time)
        writer.finish()


def write_rosbag2(folder, samples, splits=2, mode='', version=9):
    """Samples as ``ros2 bag record -s mcap`` lays out a split recording.

    A folder of ``NAME_0.mcap``, ``NAME_1.mcap``, ... beside its metadata.yaml (rosbag2's
    fields, Jazzy's version 9; compression_mode FILE: the files ``.mcap.zstd``; MESSAGE:
    each message's data zstd). The relative paths of version 3 and older begin with the
    folder's name. Returns the files' names as metadata.yaml lists them.
    """
    from mcap.reader import make_reader
    folder.mkdir()
    cuts = np.linspace(0, len(samples[0]), splits + 1).astype(int)
    names, files, topics = [], [], {}
    for k, (a, b) in enumerate(zip(cuts[:-1], cuts[1:])):
        path = folder / f'{folder.name}_{k}.mcap'
        write_recording(path, *(np.asarray(column)[a:b] for column in samples))
        with path.open('rb') as stream:
            summary = make_reader(stream).get_summary()
        statistics = summary.statistics
        for channel_id, count in statistics.channel_message_counts.items():
            channel = summary.channels[channel_id]
            kind = summary.schemas[channel.schema_id].name
            topics[channel.topic] = (kind, topics.get(channel.topic, (kind, 0))[1] + count)
        if mode == 'message':
            compress_messages(path)
        if mode == 'file':
            squeezed = path.with_name(path.name + '.zstd')
            squeezed.write_bytes(zstandard.ZstdCompressor().compress(path.read_bytes()))
            path.unlink()
            path = squeezed
        name = path.name if version >= 4 else f'{folder.name}/{path.name}'
        names.append(name)
        files.append({'path': name,
                      'starting_time': {'nanoseconds_since_epoch':
                                        statistics.message_start_time},
                      'duration': {'nanoseconds': statistics.message_end_time
                                   - statistics.message_start_time},
                      'message_count': statistics.message_count})
    start = files[0]['starting_time']['nanoseconds_since_epoch']
    end = files[-1]['starting_time']['nanoseconds_since_epoch'] + files[-1]['duration'][
        'nanoseconds']
    information = {
        'version': version, 'storage_identifier': 'mcap', 'duration': {'nanoseconds':
                                                                       end - start},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': sum(f['message_count'] for f in files),
        'topics_with_message_count': [
            {'topic_metadata': {'name': topic, 'type': kind, 'serialization_format': 'cdr',
                                'offered_qos_profiles': '', 'type_description_hash': ''},
             'message_count': count} for topic, (kind, count) in topics.items()],
        'compression_format': 'zstd' if mode else '',
        'compression_mode': mode.upper(), 'relative_file_paths': names, 'files': files,
        'custom_data': {}, 'ros_distro': 'jazzy'}
    (folder / 'metadata.yaml').write_text(yaml.safe_dump(
        {'rosbag2_bagfile_information': information}, sort_keys=False))
    return names


def test_a_split_rosbag2_folder_fits_as_its_single_file(capsys, tmp_path, bag):
    folder = tmp_path / 'rig'
    assert write_rosbag2(folder, rig(0)[1:]) == ['rig_0.mcap', 'rig_1.mcap']
    assert main(['fit', '--bag', str(bag), '--json']) == 0
    single = json.loads(capsys.readouterr().out)
    assert main(['fit', '--bag', str(folder), '--json']) == 0
    split = json.loads(capsys.readouterr().out)
    # the windows, the messages, the fit, its errors: all the same
    assert split == single and split['messages'] == 3 * 60001 and len(split['windows']) == 15


def test_metadata_yaml_says_which_files_are_the_recording(tmp_path, bag):
    samples = rig(0)[1:]
    whole = read_series(bag)
    folder = tmp_path / 'rig'
    write_rosbag2(folder, samples, splits=3)
    # a file the recording does not list (a copy left beside it) is not read
    (folder / 'rig_1.mcap').rename(folder / 'rig_10.mcap')
    text = (folder / 'metadata.yaml').read_text().replace('rig_1.mcap', 'rig_10.mcap')
    (folder / 'metadata.yaml').write_text(text)
    write_recording(folder / 'copy.mcap', *(np.asarray(c)[:100] for c in samples))
    series = read_series(folder)
    assert series.messages == whole.messages
    np.testing.assert_array_equal(series.force, whole.force)
    np.testing.assert_array_equal(series.time, whole.time)
    # without metadata.yaml (a recorder killed before it wrote it): every .mcap, by its
    # split index (rig_10 after rig_2), the copy with them
    (folder / 'metadata.yaml').unlink()
    assert read_series(folder).messages == whole.messages + 300


@pytest.mark.parametrize('mode, version', [('file', 9), ('message', 9), ('', 3)])
def test_compressed_and_old_rosbag2_folders_read_as_the_file(tmp_path, bag, mode, version):
    folder = tmp_path / 'rig'
    names = write_rosbag2(folder, rig(0)[1:], mode=mode, version=version)
    if mode == 'file':
        assert names == ['rig_0.mcap.zstd', 'rig_1.mcap.zstd']
    if version == 3:
        assert names == ['rig/rig_0.mcap', 'rig/rig_1.mcap']
    series, whole = read_series(folder), read_series(bag)
    for name in ('time', 'pressure', 'length', 'force'):
        np.testing.assert_array_equal(getattr(series, name), getattr(whole, name))


def test_rosbag2_folders_the_reader_cannot_take_are_refused(capsys, tmp_path):
    time = np.arange(100) / 100.0
    samples = (time, np.full(100, 1e5), np.full(100, 0.1), np.full(100, 5.0))
    empty = tmp_path / 'empty'
    empty.mkdir()
    assert 'a folder without .mcap files' in refused(capsys, tmp_path, '--bag', str(empty))
    # sqlite3 storage, with its metadata.yaml and without
    sqlite = tmp_path / 'sqlite'
    write_rosbag2(sqlite, samples)
    for file in sqlite.glob('*.mcap'):
        file.unlink()
    (sqlite / 'sqlite_0.db3').write_bytes(b'SQLite format 3\0')
    text = (sqlite / 'metadata.yaml').read_text()
    (sqlite / 'metadata.yaml').write_text(text.replace('storage_identifier: mcap',
                                                       'storage_identifier: sqlite3'))
    err = refused(capsys, tmp_path, '--bag', str(sqlite))
    assert 'in sqlite3 storage; only mcap storage is read' in err
    (sqlite / 'metadata.yaml').unlink()
    err = refused(capsys, tmp_path, '--bag', str(sqlite))
    assert 'in sqlite3 storage (.db3); only mcap storage is read' in err
    # a file metadata.yaml names that is not there
    missing = tmp_path / 'missing'
    write_rosbag2(missing, samples)
    (missing / 'missing_1.mcap').unlink()
    err = refused(capsys, tmp_path, '--bag', str(missing))
    assert 'missing_1.mcap, listed in metadata.yaml, is not there' in err
    # a metadata.yaml that is not rosbag2's, one that lists no file, a compression not read
    (missing / 'metadata.yaml').write_text('just: [a, list]\n')
    assert 'not a rosbag2 metadata file' in refused(capsys, tmp_path, '--bag', str(missing))
    (missing / 'metadata.yaml').write_text('rosbag2_bagfile_information:\n'
                                           '  storage_identifier: mcap\n')
    assert 'relative_file_paths lists no file' in refused(capsys, tmp_path, '--bag',
                                                          str(missing))
    (missing / 'metadata.yaml').write_text(
        'rosbag2_bagfile_information:\n  storage_identifier: mcap\n'
        '  compression_format: lz4\n  compression_mode: FILE\n'
        '  relative_file_paths: [missing_0.mcap]\n')
    err = refused(capsys, tmp_path, '--bag', str(missing))
    assert "compression_format 'lz4': only zstd is read" in err


# -- the command line ---------------------------------------------------------------------

def test_fit_bag_prints_the_parameters_with_held_out_errors(capsys, tmp_path, bag):
    out = tmp_path / 'calibrated.yaml'
    assert main(['fit', '--bag', str(bag), '--out', str(out), '--json']) == 0
    fields = json.loads(capsys.readouterr().out)
    hidden = rig(0)[0]
    z = np.abs(np.array([fields['E_s'], fields['Ef_Af']]) - products(hidden)) / np.array(
        [fields['E_s_stderr'], fields['Ef_Af_stderr']])
    assert np.all(z <= 3)
    assert fields['rows'] == 15 and len(fields['windows']) == 15
    assert fields['held_out']['scheme'] == 'leave-one-pressure-level-out'
    assert fields['held_out']['max_percent'] < 0.5 and fields['residual_max_percent'] < 0.5
    assert [w['branch'] for w in fields['windows']].count('deflation') == 7
    assert fields['hysteresis']['gap_percent'] < 0.1
    calibrated = load_parameters(out)
    assert calibrated.rubber_youngs_modulus * calibrated.wall_thickness == pytest.approx(
        fields['E_s'])
    assert main(['fit', '--bag', str(bag)]) == 0
    text = capsys.readouterr().out
    assert 'held-out max [% Fmax]' in text and 'hysteresis gap [N]' in text
    assert '8 inflation, 7 deflation' in text


def refused(capsys, tmp_path, *argv):
    """``sfm fit`` with ``argv``: exit 2, one line on stderr, no --out written."""
    out = tmp_path / 'never.yaml'
    assert main(['fit', *argv, '--out', str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith('sfm: error: ')
    assert not out.exists()
    return err


def test_a_bag_without_the_topics_names_them_and_the_ones_it_has(capsys, tmp_path):
    path = tmp_path / 'other.mcap'
    write_recording(path, np.arange(10) / 100, np.full(10, 1e5), np.full(10, 0.1),
                    np.full(10, 5.0), RecordingOptions(length_topic='/rig/length'))
    err = refused(capsys, tmp_path, '--bag', str(path))
    assert 'no topic /muscle/length' in err
    assert f'/rig/length ({FLOAT_TYPE})' in err and f'/muscle/pressure ({PRESSURE_TYPE})' in err


def test_topics_of_the_wrong_type_are_refused(capsys, tmp_path):
    path = tmp_path / 'wrong.mcap'
    # the pressure written where the length should be: a FluidPressure on /muscle/length
    write_recording(path, np.arange(10) / 100, np.full(10, 1e5), np.full(10, 0.1),
                    np.full(10, 5.0), RecordingOptions(pressure_topic='/muscle/length',
                                                       length_topic='/muscle/pressure'))
    err = refused(capsys, tmp_path, '--bag', str(path))
    assert f'topic /muscle/pressure is {FLOAT_TYPE}; the pressure must be {PRESSURE_TYPE}' in err


def test_a_recording_without_a_quasi_static_window_is_refused(capsys, tmp_path):
    time = np.arange(3000) / 1000.0
    path = tmp_path / 'ramp.mcap'
    write_recording(path, time, 1e5 * (1 + time), 0.1 - 0.003 * time, 100 * (1 + time))
    err = refused(capsys, tmp_path, '--bag', str(path))
    assert 'no quasi-static window' in err and '--pressure-rate' in err


def test_too_few_windows_for_the_parameters_are_refused(capsys, tmp_path):
    time = np.arange(5000) / 1000.0
    path = tmp_path / 'two.mcap'
    pressure = np.where(time < 2.5, 1e5, 2e5)
    write_recording(path, time, pressure, np.full(time.size, 0.098), pressure / 200)
    err = refused(capsys, tmp_path, '--bag', str(path))
    assert '2 quasi-static windows' in err and 'need at least 3' in err


def test_a_truncated_recording_is_refused(capsys, tmp_path, bag):
    path = tmp_path / 'cut.mcap'
    path.write_bytes(bag.read_bytes()[: bag.stat().st_size // 2])
    err = refused(capsys, tmp_path, '--bag', str(path))
    assert 'truncated or not an MCAP file' in err
    path.write_bytes(b'not a recording at all')
    assert 'truncated or not an MCAP file' in refused(capsys, tmp_path, '--bag', str(path))


def test_fit_takes_a_csv_or_a_bag_not_both(capsys, tmp_path, bag):
    assert 'one of them' in refused(capsys, tmp_path)
    assert 'one of them' in refused(capsys, tmp_path, 'data.csv', '--bag', str(bag))
    assert 'no such file' in refused(capsys, tmp_path, '--bag', str(tmp_path / 'none.mcap'))
    empty = tmp_path / 'empty'
    empty.mkdir()
    assert 'without .mcap files' in refused(capsys, tmp_path, '--bag', str(empty))


def test_a_window_rule_out_of_range_is_refused_naming_it(capsys, tmp_path, bag):
    assert 'quiet_time = 0.0: expected a finite value > 0' in refused(
        capsys, tmp_path, '--bag', str(bag), '--quiet-time', '0')
    assert 'ambient_pressure = -5.0' in refused(capsys, tmp_path, '--bag', str(bag),
                                                '--ambient-pressure', '-5')
    assert 'folds = 1: expected 2 to 15' in refused(capsys, tmp_path, '--bag', str(bag),
                                                    '--folds', '1')


def test_the_help_says_the_recording_options_defaults():
    # the parser leaves them to RecordingOptions (None), and its help says them
    from sfm_core.cli.main import _parser
    text = _parser()._subparsers._group_actions[0].choices['fit'].format_help()
    default = RecordingOptions()
    for value in (default.pressure_topic, default.length_topic, default.force_topic,
                  f'{default.ambient_pressure:g}', f'{default.tolerance:g}',
                  f'{default.pressure_rate:g}', f'{default.rate_span:g}',
                  f'{default.quiet_time:g}', f'default: {default.force_axis}'):
        assert f'{value})' in text or f'{value};' in text, value
    assert 'default: 5e-4' in text and default.length_rate == 5e-4
