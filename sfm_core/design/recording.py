"""Static points from the rig's own recording: an MCAP bag (ROS 2 CDR) in, Measurements out.

A ROS lab records its rig with ``ros2 bag record`` (MCAP, Jazzy's default): a pressure
(sensor_msgs/FluidPressure), a length (std_msgs/Float64) and a load cell's force
(std_msgs/Float64, or geometry_msgs/WrenchStamped with an axis). This module reads the
three topics (a file, or a rosbag2 folder of them), aligns them by their time stamps,
converts the pressure to gauge, finds the quasi-static windows (pressure and length rates
below thresholds for a stated time), makes each window one static point with its spread,
and labels it inflation or deflation (the rubber's hysteresis keeps the two apart).

The three message types are decoded here from their CDR bytes (their layout is fixed by
the ROS 2 definitions below), which is faster than ``mcap_ros2``'s generic decoder, and
encoded here for :func:`write_recording` (the same bytes as ``mcap_ros2``'s encoder);
``mcap`` itself reads and writes the file. SI units; times are the recorder's log times
[s].
"""

from __future__ import annotations

import math
import re
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..parameter_file import INPUT_SETTINGS
from .fit import Measurements, pressure_levels

PRESSURE_TYPE = 'sensor_msgs/msg/FluidPressure'
FLOAT_TYPE = 'std_msgs/msg/Float64'
WRENCH_TYPE = 'geometry_msgs/msg/WrenchStamped'
#: The types each topic may have.
TOPIC_TYPES = {'pressure': (PRESSURE_TYPE,), 'length': (FLOAT_TYPE,),
               'force': (FLOAT_TYPE, WRENCH_TYPE)}
#: The axes a WrenchStamped's force may be read along (a leading '-' flips its sign).
FORCE_AXES = ('x', 'y', 'z', '-x', '-y', '-z')

_SEPARATOR = '=' * 80 + '\n'
_HEADER = ('MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n'
           + _SEPARATOR + 'MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n')
_VECTOR = 'MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n'
#: The ROS 2 Jazzy message definitions, with their dependencies as rosbag2 writes them.
MESSAGE_DEFINITIONS = {
    FLOAT_TYPE: 'float64 data\n',
    PRESSURE_TYPE: ('std_msgs/Header header\nfloat64 fluid_pressure\nfloat64 variance\n'
                    + _SEPARATOR + _HEADER),
    WRENCH_TYPE: ('std_msgs/Header header\nWrench wrench\n' + _SEPARATOR
                  + 'MSG: geometry_msgs/Wrench\nVector3 force\nVector3 torque\n'
                  + _SEPARATOR + _VECTOR + _SEPARATOR + _HEADER),
}

_SETTINGS = {setting.name: setting for setting in INPUT_SETTINGS}


@dataclass(frozen=True)
class RecordingOptions:
    """How to read a recording and where its quasi-static windows are.

    Attributes
    ----------
    pressure_topic, length_topic, force_topic : str
        The topics (the plant node's names under the ``/muscle`` namespace by default).
    force_axis : str
        For a WrenchStamped force: the axis of its force, one of :data:`FORCE_AXES`.
    pressure_reference : str
        ``'absolute'`` (FluidPressure's definition; gauge = reading - ambient) or
        ``'gauge'``, as the nodes' setting of that name.
    ambient_pressure : float [Pa]
        The nodes' ``ambient_pressure``, in [0, 1e7].
    tolerance : float [s]
        A force sample takes the nearest pressure and length within this time, > 0.
    pressure_rate : float [Pa/s]
        A quasi-static pressure changes slower than this, > 0.
    length_rate : float [m/s]
        A quasi-static length changes slower than this, > 0.
    rate_span : float [s]
        The rates are the difference of the means over this span after and before a
        sample, divided by half of it (a slope robust to the sensors' noise), > 0.
    quiet_time : float [s]
        The least time a window holds both rates below their thresholds, > 0.
    """

    pressure_topic: str = '/muscle/pressure'
    length_topic: str = '/muscle/length'
    force_topic: str = '/muscle/measured_force'
    force_axis: str = 'z'
    pressure_reference: str = str(_SETTINGS['pressure_reference'].default)
    ambient_pressure: float = float(_SETTINGS['ambient_pressure'].default)
    tolerance: float = 0.005
    pressure_rate: float = 2000.0
    length_rate: float = 5e-4
    rate_span: float = 0.1
    quiet_time: float = 1.0

    def __post_init__(self):
        for name in ('pressure_topic', 'length_topic', 'force_topic'):
            value = getattr(self, name)
            if not isinstance(value, str) or not value.strip():
                raise ValueError(f'{name} = {value!r}: expected a topic name')
        if self.force_axis not in FORCE_AXES:
            raise ValueError(f'force_axis = {self.force_axis!r}: expected one of '
                             f'{", ".join(FORCE_AXES)}')
        for name in ('pressure_reference', 'ambient_pressure'):
            error = _SETTINGS[name].error(getattr(self, name))
            if error:
                raise ValueError(error)
        for name in ('tolerance', 'pressure_rate', 'length_rate', 'rate_span', 'quiet_time'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f'{name} = {value!r}: expected a finite value > 0')

    def topics(self) -> dict[str, str]:
        """The three topics by role (pressure, length, force)."""
        return {'pressure': self.pressure_topic, 'length': self.length_topic,
                'force': self.force_topic}


class Series(NamedTuple):
    """The recording's force samples with the pressure and length nearest each in time.

    Attributes
    ----------
    time : ndarray [s]
        The force samples' log times, from the recording's first message.
    pressure : ndarray [Pa]
        Gauge.
    length : ndarray [m]
    force : ndarray [N]
    unmatched : int
        Force samples left out: no pressure or no length within the tolerance.
    messages : int
        The messages read on the three topics.
    """

    time: np.ndarray
    pressure: np.ndarray
    length: np.ndarray
    force: np.ndarray
    unmatched: int
    messages: int


class Windows(NamedTuple):
    """The quasi-static windows of a series, one static point each.

    Attributes
    ----------
    start, end : ndarray [s]
    pressure, length, force : ndarray [Pa], [m], [N]
        The means over each window (pressure gauge).
    pressure_spread, length_spread, force_spread : ndarray [Pa], [m], [N]
        Their standard deviations within each window.
    samples : ndarray of int
    inflation : ndarray of bool
        True where the window's pressure was reached from below (rising), False where
        from above (falling).
    at_rest : int
        Windows at no pressure (below 2 % of the highest), left out of the points.
    """

    start: np.ndarray
    end: np.ndarray
    pressure: np.ndarray
    length: np.ndarray
    force: np.ndarray
    pressure_spread: np.ndarray
    length_spread: np.ndarray
    force_spread: np.ndarray
    samples: np.ndarray
    inflation: np.ndarray
    at_rest: int

    def measurements(self) -> Measurements:
        """The windows as the calibration's static points."""
        return Measurements(self.pressure.copy(), self.length.copy(), self.force.copy())

    def force_errors(self) -> np.ndarray | None:
        """The standard errors of the windows' mean forces [N]: spread / sqrt(samples).

        None where a window's force has no spread (an ideal load cell): the fit's errors
        then come from its residuals alone.
        """
        errors = self.force_spread / np.sqrt(self.samples)
        return errors if np.all(errors > 0.0) else None


class Hysteresis(NamedTuple):
    """Force against pressure on the two branches, at the levels both reached.

    Attributes
    ----------
    pressure : ndarray [Pa]
        The levels' mean gauge pressures.
    inflation_force, deflation_force : ndarray [N]
        The mean force of each branch's windows at each level.
    gap : float [N]
        The largest |deflation - inflation| force (NaN where no level has both).
    gap_share : float [%]
        ``gap`` as a share of the largest measured force.
    """

    pressure: np.ndarray
    inflation_force: np.ndarray
    deflation_force: np.ndarray
    gap: float
    gap_share: float


# -- reading -----------------------------------------------------------------------------

class _BagFile(NamedTuple):
    """One MCAP file of a recording, and how rosbag2 compressed it."""

    path: Path
    whole: bool        # the file itself is zstd (rosbag2's compression_mode FILE)
    messages: bool     # each message's data is zstd (compression_mode MESSAGE)


def _split_index(path: Path) -> tuple:
    """Sort key: rosbag2's split files (``rig_2.mcap`` before ``rig_10.mcap``)."""
    return tuple(int(part) if part.isdigit() else part
                 for part in re.split(r'(\d+)', path.name))


def _bag_folder(path: Path) -> list[_BagFile]:
    """The MCAP files of a rosbag2 folder, in the order its metadata.yaml lists them.

    rosbag2 writes ``metadata.yaml`` when the recording closes: its
    ``rosbag2_bagfile_information`` names the storage (``storage_identifier``), the
    files (``relative_file_paths``: relative to the folder, or to the folder's parent
    in bags of version 3 and older, whose paths begin with the folder's name) and the
    compression (``compression_format`` zstd, ``compression_mode`` FILE or MESSAGE). A
    folder without it (a recorder killed before it closed) gives its ``.mcap`` files in
    the order of their split index.
    """
    metadata = path / 'metadata.yaml'
    if not metadata.is_file():
        if any(path.glob('*.db3')):
            raise ValueError(f'{path}: a rosbag2 folder in sqlite3 storage (.db3); only '
                             'mcap storage is read (record with ros2 bag record -s mcap, '
                             'or convert it with ros2 bag convert)')
        files = sorted(path.glob('*.mcap'), key=_split_index)
        if not files:
            raise ValueError(f'{path}: a folder without .mcap files (a rosbag2 recording '
                             'in MCAP holds them beside its metadata.yaml)')
        return [_BagFile(file, False, False) for file in files]
    import yaml

    try:
        information = yaml.safe_load(metadata.read_text())['rosbag2_bagfile_information']
        storage = str(information.get('storage_identifier', ''))
        names = information.get('relative_file_paths') or []
        version = int(information.get('version', 4))
        mode = str(information.get('compression_mode') or 'none').lower()
        compression = str(information.get('compression_format') or '').lower()
        if not (isinstance(names, list) and all(isinstance(n, str) for n in names)):
            raise TypeError('relative_file_paths is not a list of paths')
    except Exception as error:
        raise ValueError(f'{metadata}: not a rosbag2 metadata file ({type(error).__name__}: '
                         f'{error})') from None
    if storage != 'mcap':
        raise ValueError(f'{path}: a rosbag2 folder in {storage or "unnamed"} storage; only '
                         'mcap storage is read (record with ros2 bag record -s mcap, or '
                         'convert it with ros2 bag convert)')
    if mode not in ('none', 'file', 'message'):
        raise ValueError(f'{metadata}: compression_mode {mode!r}: expected FILE or MESSAGE')
    if mode != 'none' and compression != 'zstd':
        raise ValueError(f'{metadata}: compression_format {compression!r}: only zstd is '
                         'read')
    if not names:
        raise ValueError(f'{metadata}: relative_file_paths lists no file')
    base = path if version >= 4 else path.parent
    files = []
    for name in names:
        file = base / name
        if not file.is_file():
            raise ValueError(f'{path}: {name}, listed in metadata.yaml, is not there')
        files.append(_BagFile(file, mode == 'file', mode == 'message'))
    return files


def _bag_files(path: Path) -> list[_BagFile]:
    """The MCAP files of a file or of a rosbag2 folder, in order."""
    if path.is_dir():
        return _bag_folder(path)
    if not path.is_file():
        raise ValueError(f'{path}: no such file or folder')
    return [_BagFile(path, path.suffix == '.zstd', False)]


def _open(file: _BagFile):
    """The file's bytes as a seekable stream: a zstd file decompressed into memory."""
    if not file.whole:
        return file.path.open('rb')
    import io

    import zstandard

    with file.path.open('rb') as compressed:
        return io.BytesIO(zstandard.ZstdDecompressor().stream_reader(compressed).read())


def _read_raw(path: Path, options: RecordingOptions) -> tuple[dict, dict, dict]:
    """Per role: the messages' log times [ns] and values, in file order; and the types."""
    from mcap.reader import make_reader

    topics = options.topics()
    times = {role: [] for role in topics}
    values = {role: [] for role in topics}
    types: dict[str, str] = {}
    for bag_file in _bag_files(path):
        file = bag_file.path
        try:
            with _open(bag_file) as stream:
                reader = make_reader(stream)
                summary = reader.get_summary()
                if summary is None:
                    raise ValueError(f'{file}: an MCAP file without its summary (index); '
                                     'was the recording stopped before it closed?')
                seen = {channel.topic: (summary.schemas[channel.schema_id].name
                                        if channel.schema_id in summary.schemas else '')
                        for channel in summary.channels.values()}
                _check_topics(file, topics, seen, final=False)
                types.update(seen)
                slots = {}
                for channel in summary.channels.values():
                    for role, topic in topics.items():
                        if channel.topic == topic:
                            slots[channel.id] = _Slot(role, seen[topic], options.force_axis,
                                                      times[role], values[role],
                                                      bag_file.messages)
                for index in summary.chunk_indexes:
                    if slots.keys() & index.message_index_offsets.keys():
                        _scan_chunk(stream, index, slots)
                if not summary.chunk_indexes:     # messages outside chunks: mcap's own way
                    for _, channel, message in reader.iter_messages(
                            topics=list(topics.values()), log_time_order=False):
                        slots[channel.id].add(message.data, 0, len(message.data),
                                              message.log_time)
        except ValueError:
            raise
        except Exception as error:
            # mcap's own errors, EOFError, struct.error and the compressions' (lz4,
            # zstandard) all mean one thing here: the bytes are not a whole MCAP file
            raise ValueError(f'{file}: truncated or not an MCAP file '
                             f'({type(error).__name__}: {error})') from None
    _check_topics(path, topics, types, final=True)
    return times, values, types


_UNSIGNED_LONG = struct.Struct('<Q').unpack_from
_UNSIGNED_SHORT = struct.Struct('<H').unpack_from
_UNSIGNED = struct.Struct('<I').unpack_from
_DOUBLE = struct.Struct('<d').unpack_from
_MESSAGE_OPCODE = 0x05
#: A Message record's fields before its data: channel (2), sequence (4), two times (8 + 8).
_MESSAGE_FIELDS = 22


class _Slot:
    """Where one channel's messages go: its role, its type, and the lists it fills."""

    def __init__(self, role: str, kind: str, axis: str, times: list, values: list,
                 compressed: bool = False):
        self.role, self.kind, self.times, self.values = role, kind, times, values
        # rosbag2's compression_mode MESSAGE: each message's CDR bytes one zstd frame
        self.decompress = None
        if compressed:
            import zstandard
            self.decompress = zstandard.ZstdDecompressor().decompressobj
        # a Vector3's x, y, z follow one another as float64s
        self.offset = 8 * 'xyz'.index(axis[-1]) if kind == WRENCH_TYPE else 0
        self.sign = -1.0 if kind == WRENCH_TYPE and axis.startswith('-') else 1.0

    def add(self, buffer, start: int, end: int, log_time: int) -> None:
        """Decode the CDR message in ``buffer[start:end]``."""
        if self.decompress is not None:
            buffer = self.decompress().decompress(bytes(buffer[start:end]))
            start, end = 0, len(buffer)
        if end - start < 12 or buffer[start + 1] != 1:
            raise ValueError(f'the {self.role} topic holds a message that is not '
                             f'little-endian CDR {self.kind} ({end - start} bytes)')
        if self.kind == FLOAT_TYPE:
            place = start + 4
        else:
            # after a std_msgs/Header: stamp (8 bytes), frame_id (a length and its bytes),
            # then float64s aligned to 8 from the end of the 4-byte encapsulation
            header = 12 + _UNSIGNED(buffer, start + 12)[0]
            place = start + 4 + header + (-header) % 8 + self.offset
        if place + 8 > end:
            raise ValueError(f'the {self.role} topic holds a message too short for '
                             f'{self.kind} ({end - start} bytes)')
        self.times.append(log_time)
        self.values.append(self.sign * _DOUBLE(buffer, place)[0])


def _scan_chunk(stream, index, slots: dict) -> None:
    """Decode the wanted messages of one chunk, straight from its records' bytes."""
    from mcap.data_stream import ReadDataStream
    from mcap.records import Chunk
    from mcap.stream_reader import get_chunk_data_stream

    stream.seek(index.chunk_start_offset + 1 + 8)        # past the opcode and length
    chunk = Chunk.read(ReadDataStream(stream))
    data, size = get_chunk_data_stream(chunk)
    buffer = data.read(size)
    if len(buffer) != size:
        raise EOFError(f'a chunk holds {len(buffer)} of its {size} bytes')
    position = 0
    while position < size:
        opcode = buffer[position]
        body = position + 9
        position = body + _UNSIGNED_LONG(buffer, position + 1)[0]
        if opcode != _MESSAGE_OPCODE:
            continue
        slot = slots.get(_UNSIGNED_SHORT(buffer, body)[0])
        if slot is not None:
            if position > size:
                raise EOFError('a message runs past its chunk')
            slot.add(buffer, body + _MESSAGE_FIELDS, position,
                     _UNSIGNED_LONG(buffer, body + 6)[0])


def _check_topics(path, topics: dict[str, str], types: dict[str, str], final: bool) -> None:
    """Refuse a recording whose topics are missing or of the wrong type, naming them."""
    missing = [topic for topic in topics.values() if topic not in types]
    if missing and final:
        listed = ', '.join(f'{t} ({types[t]})' for t in sorted(types)) or 'none'
        raise ValueError(f'{path}: no topic {", ".join(missing)} in the recording '
                         f'(its topics: {listed}); name them with --pressure-topic, '
                         '--length-topic, --force-topic')
    for role, topic in topics.items():
        if topic in types and types[topic] not in TOPIC_TYPES[role]:
            raise ValueError(f'{path}: topic {topic} is {types[topic] or "untyped"}; '
                             f'the {role} must be {" or ".join(TOPIC_TYPES[role])}')


def _nearest(times: np.ndarray, at: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The index of the sample of ``times`` nearest each of ``at``, and its distance."""
    right = np.clip(np.searchsorted(times, at), 1, len(times) - 1)
    left = right - 1
    pick = np.where(np.abs(times[right] - at) < np.abs(at - times[left]), right, left)
    return pick, np.abs(times[pick] - at)


def read_series(path: str | Path, options: RecordingOptions = RecordingOptions()) -> Series:
    """Read the three topics of a recording and align them on the force samples.

    Parameters
    ----------
    path : str or Path
        An MCAP file, or a rosbag2 folder (mcap storage): the files its metadata.yaml
        lists, in that order, zstd-compressed per file or per message or not.
    options : RecordingOptions

    Returns
    -------
    Series
        Each force sample with the pressure and length nearest it in log time (within
        ``options.tolerance``), the pressure converted to gauge.

    Raises
    ------
    ValueError
        In one line: a file that is not there, is truncated or not MCAP; a rosbag2
        folder in another storage (sqlite3), whose metadata.yaml lists a file not there
        or nothing, or is not rosbag2's, or names a compression other than zstd; a
        topic missing (the recording's topics listed) or of the wrong type; a topic
        without messages; values that are not finite; no force sample with a pressure
        and a length near it.
    """
    path = Path(path)
    times, values_of, types = _read_raw(path, options)
    counts = {role: len(values_of[role]) for role in values_of}
    empty = [options.topics()[role] for role, count in counts.items() if count == 0]
    if empty:
        raise ValueError(f'{path}: no message on {", ".join(empty)}')
    start = min(min(times[role]) for role in times)
    series = {}
    for role, topic in options.topics().items():
        values = np.array(values_of[role], dtype=float)
        if not np.all(np.isfinite(values)):
            bad = int(np.flatnonzero(~np.isfinite(values))[0])
            raise ValueError(f'{path}: {topic}: message {bad + 1} holds {values[bad]!r}; '
                             'expected finite values')
        stamps = (np.asarray(times[role], dtype=np.int64) - start) * 1e-9
        order = np.argsort(stamps, kind='stable')
        series[role] = (stamps[order], values[order])
    force_time, force = series['force']
    keep = np.ones(force.size, dtype=bool)
    matched = {}
    for role in ('pressure', 'length'):
        stamps, values = series[role]
        if stamps.size == 1:
            pick, distance = np.zeros(force.size, dtype=int), np.abs(force_time - stamps[0])
        else:
            pick, distance = _nearest(stamps, force_time)
        keep &= distance <= options.tolerance
        matched[role] = values[pick]
    if not keep.any():
        raise ValueError(f'{path}: no force sample has a pressure and a length within '
                         f'{options.tolerance:g} s (--tolerance)')
    pressure = matched['pressure'][keep]
    if options.pressure_reference == 'absolute':
        pressure = pressure - options.ambient_pressure
    return Series(force_time[keep], pressure, matched['length'][keep], force[keep],
                  int(np.sum(~keep)), int(sum(counts.values())))


# -- quasi-static windows ---------------------------------------------------------------

def _rates(time: np.ndarray, values: np.ndarray, span: float) -> np.ndarray:
    """Mean after minus mean before each sample over ``span`` / 2 each, per ``span`` / 2.

    NaN where the span reaches past the series' ends.
    """
    half = 0.5 * span
    sums = np.concatenate([[0.0], np.cumsum(values - values[0])])
    index = np.arange(time.size)
    left = np.searchsorted(time, time - half, side='left')
    right = np.searchsorted(time, time + half, side='right')
    before = (sums[index + 1] - sums[left]) / (index + 1 - left)
    after = (sums[right] - sums[index]) / np.maximum(right - index, 1)
    rates = (after - before) / half
    rates[(time - half < time[0]) | (time + half > time[-1])] = np.nan
    return rates


def quasi_static_windows(series: Series,
                         options: RecordingOptions = RecordingOptions()) -> Windows:
    """The stretches where pressure and length hold still, one static point each.

    A sample is quiet where both rates (:func:`_rates` over ``options.rate_span``) are
    below their thresholds; a run of quiet samples (no gap in it longer than the span)
    that lasts ``options.quiet_time`` is a window. Its branch is inflation where its
    pressure is above the window before (or above the recording's first pressure, for
    the first), deflation where below. Windows below 2 % of the highest pressure are the
    muscle at rest: counted, not kept.

    Raises
    ------
    ValueError
        If no window is found (saying the thresholds and the least rates seen).
    """
    time = series.time
    if time.size < 3:
        raise ValueError(f'{time.size} aligned samples: no quasi-static window can be found')
    pressure_rate = _rates(time, series.pressure, options.rate_span)
    length_rate = _rates(time, series.length, options.rate_span)
    with np.errstate(invalid='ignore'):
        quiet = ((np.abs(pressure_rate) < options.pressure_rate)
                 & (np.abs(length_rate) < options.length_rate))
    # the runs of quiet samples, split where the samples pause longer than the span
    edges = np.diff(quiet.astype(np.int8))
    breaks = np.flatnonzero(np.diff(time) > options.rate_span)
    starts = set(np.flatnonzero(edges == 1) + 1) | set(breaks + 1)
    ends = set(np.flatnonzero(edges == -1) + 1) | set(breaks + 1)
    if quiet[0]:
        starts.add(0)
    cuts = sorted(starts | ends | {0, time.size})
    runs = [(a, b) for a, b in zip(cuts[:-1], cuts[1:])
            if quiet[a] and time[b - 1] - time[a] >= options.quiet_time]
    if not runs:
        least = (np.nanmin(np.abs(pressure_rate)) if np.any(np.isfinite(pressure_rate))
                 else math.nan)
        raise ValueError(
            f'no quasi-static window in {time[-1] - time[0]:.3g} s of recording: pressure '
            f'rate below {options.pressure_rate:g} Pa/s and length rate below '
            f'{options.length_rate:g} m/s for {options.quiet_time:g} s nowhere (least '
            f'pressure rate {least:.3g} Pa/s); see --pressure-rate, --length-rate, '
            '--quiet-time')
    columns = {name: [] for name in Windows._fields[:9]}
    for a, b in runs:
        columns['start'].append(time[a])
        columns['end'].append(time[b - 1])
        for name in ('pressure', 'length', 'force'):
            values = getattr(series, name)[a:b]
            columns[name].append(float(np.mean(values)))
            columns[f'{name}_spread'].append(float(np.std(values)))
        columns['samples'].append(b - a)
    arrays = {name: np.array(values) for name, values in columns.items()}
    previous = np.concatenate([[series.pressure[0]], arrays['pressure'][:-1]])
    inflation = arrays['pressure'] >= previous
    pressed = arrays['pressure'] > 0.02 * max(float(np.max(arrays['pressure'])), 0.0)
    return Windows(**{name: values[pressed] for name, values in arrays.items()},
                   inflation=inflation[pressed], at_rest=int(np.sum(~pressed)))


def hysteresis(windows: Windows, tolerance: float = 0.01) -> Hysteresis:
    """The two branches' forces at the pressure levels both reached.

    Levels are the windows' pressures within ``tolerance`` of the highest of one another
    (:func:`sfm_core.design.fit.pressure_levels`).
    """
    if windows.pressure.size == 0:
        return Hysteresis(np.empty(0), np.empty(0), np.empty(0), math.nan, math.nan)
    levels = pressure_levels(windows.pressure, tolerance)
    rows = []
    for level in np.unique(levels):
        here = levels == level
        up, down = here & windows.inflation, here & ~windows.inflation
        if up.any() and down.any():
            rows.append((float(np.mean(windows.pressure[here])),
                         float(np.mean(windows.force[up])), float(np.mean(windows.force[down]))))
    table = np.array(rows).reshape(-1, 3)
    gap = float(np.max(np.abs(table[:, 2] - table[:, 1]))) if rows else math.nan
    peak = float(np.max(np.abs(windows.force)))
    return Hysteresis(table[:, 0], table[:, 1], table[:, 2], gap,
                      100.0 * gap / peak if peak > 0 else math.nan)


def read_windows(path: str | Path, options: RecordingOptions = RecordingOptions(),
                 least: int = 3) -> tuple[Series, Windows]:
    """Read a recording and find its windows; refuse one with fewer than ``least``.

    Raises
    ------
    ValueError
        As :func:`read_series` and :func:`quasi_static_windows`, and for fewer than
        ``least`` windows under pressure (the points the fit needs for its two
        parameters).
    """
    series = read_series(path, options)
    windows = quasi_static_windows(series, options)
    if windows.pressure.size < least:
        raise ValueError(f'{path}: {windows.pressure.size} quasi-static windows under '
                         f'pressure ({windows.at_rest} at rest); need at least {least} '
                         'points for the fit\'s 2 parameters (record more pressure levels)')
    return series, windows


# -- writing ----------------------------------------------------------------------------

def write_recording(path: str | Path, time, pressure, length, force,
                    options: RecordingOptions = RecordingOptions(),
                    force_type: str = FLOAT_TYPE, start_ns: int = 1_700_000_000 * 10**9,
                    topics: tuple[str, ...] = ('pressure', 'length', 'force')) -> int:
    """Write samples as a rig's MCAP recording (ROS 2 CDR, real message definitions).

    Parameters
    ----------
    path : str or Path
    time : array [s]
        The samples' times, from ``start_ns`` [ns since the epoch]: their log times and
        the FluidPressure's stamps.
    pressure : array [Pa]
        Gauge; written in ``options.pressure_reference`` (absolute: + ambient).
    length, force : array [m], [N]
    options : RecordingOptions
        The topics, the force's axis (for a WrenchStamped) and the pressure's reference.
    force_type : str
        :data:`FLOAT_TYPE` or :data:`WRENCH_TYPE`.
    topics : tuple of str
        The roles to write (all three by default).

    Returns
    -------
    int
        The messages written.
    """
    if force_type not in TOPIC_TYPES['force']:
        raise ValueError(f'force_type = {force_type!r}: expected one of '
                         f'{", ".join(TOPIC_TYPES["force"])}')
    time = np.asarray(time, dtype=float)
    absolute = options.pressure_reference == 'absolute'
    reading = np.asarray(pressure, dtype=float) + (options.ambient_pressure if absolute else 0)
    sign = -1.0 if options.force_axis.startswith('-') else 1.0
    kinds = {'pressure': PRESSURE_TYPE, 'length': FLOAT_TYPE, 'force': force_type}
    names = options.topics()
    wrench = np.zeros((time.size, 6))
    if force_type == WRENCH_TYPE:
        wrench[:, 'xyz'.index(options.force_axis[-1])] = sign * np.asarray(force, dtype=float)
    values = {'pressure': np.column_stack([reading, np.zeros(time.size)]),
              'length': np.asarray(length, dtype=float).reshape(-1, 1),
              'force': wrench if force_type == WRENCH_TYPE
              else np.asarray(force, dtype=float).reshape(-1, 1)}
    stamps = start_ns + np.round(time * 1e9).astype(np.int64)
    recorder = RawRecorder(path)
    try:
        for k, stamp in enumerate(stamps.tolist()):
            header = _cdr_header(stamp // 10**9, stamp % 10**9, 'muscle')
            for role in topics:
                kind = kinds[role]
                recorder.add(names[role], kind, _cdr_message(kind, header, values[role][k]),
                             stamp)
    finally:
        recorder.close()
    return recorder.messages


#: CDR's encapsulation header: plain CDR, little endian (what rclpy serializes).
_CDR_LITTLE_ENDIAN = b'\x00\x01\x00\x00'


def _cdr_header(sec: int, nanosec: int, frame_id: str) -> bytes:
    """A std_msgs/Header's CDR bytes, padded to the 8-byte alignment of a float64 after it."""
    text = frame_id.encode() + b'\x00'
    body = struct.pack('<iII', sec, nanosec, len(text)) + text
    return body + b'\x00' * (-len(body) % 8)


def _cdr_message(kind: str, header: bytes, values: np.ndarray) -> bytes:
    """The CDR bytes of a message of ``kind`` with ``header`` and its float64 ``values``.

    The three types written are a header (or none, for Float64) followed by float64
    fields only, so their layout is the header's bytes and the values packed after it.
    """
    doubles = struct.pack(f'<{values.size}d', *values.tolist())
    if kind == FLOAT_TYPE:
        return _CDR_LITTLE_ENDIAN + doubles
    return _CDR_LITTLE_ENDIAN + header + doubles


class RawRecorder:
    """Serialized ROS 2 messages (CDR bytes, as a subscription takes them raw) to MCAP.

    Each topic's schema is its type's real definition (:data:`MESSAGE_DEFINITIONS`), as
    ``ros2 bag record`` writes it, so that :func:`read_series` and any MCAP tool read it.
    """

    def __init__(self, path: str | Path):
        from mcap.writer import Writer

        self._stream = open(path, 'wb')
        self._writer = Writer(self._stream)
        self._writer.start(profile='ros2', library='sfm')
        self._channels: dict[str, int] = {}
        self.messages = 0

    def add(self, topic: str, kind: str, data: bytes, log_time: int) -> None:
        """One message of ``kind`` (a key of :data:`MESSAGE_DEFINITIONS`) on ``topic``."""
        if topic not in self._channels:
            schema = self._writer.register_schema(kind, 'ros2msg',
                                                  MESSAGE_DEFINITIONS[kind].encode())
            self._channels[topic] = self._writer.register_channel(topic, 'cdr', schema)
        self._writer.add_message(self._channels[topic], log_time, bytes(data), log_time)
        self.messages += 1

    def close(self) -> None:
        """Write the file's index and close it (a recording without it is refused)."""
        self._writer.finish()
        self._stream.close()


__all__ = ['PRESSURE_TYPE', 'FLOAT_TYPE', 'WRENCH_TYPE', 'TOPIC_TYPES', 'FORCE_AXES',
           'MESSAGE_DEFINITIONS', 'RecordingOptions', 'Series', 'Windows', 'Hysteresis',
           'read_series', 'quasi_static_windows', 'hysteresis', 'read_windows',
           'write_recording', 'RawRecorder']
