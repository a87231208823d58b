"""Recording the suite's topics into one MCAP file in the ROS 2 format.

The file is what `ros2 bag record -s mcap` writes and `ros2 bag info`, `ros2 bag play` and
Foxglove open: profile 'ros2', one schema per message type with its full ros2msg
definition (`message_definitions`), one channel per topic with the publishers' QoS in the
`offered_qos_profiles` metadata, and the messages as the CDR bytes that arrived, unchanged
(raw subscriptions: nothing is decoded or encoded again). Log times are the reception times,
publish times the publishers' source times (ns since the epoch).

The writer is the `mcap` library (the MCAP format's reference implementation, which
mcap-ros2-support builds on): it streams chunked, compressed, indexed records into one file.
The file is written under a temporary name beside the output and renamed when complete, so a
failed or interrupted run never leaves a file under the output name.
"""

from dataclasses import dataclass
import math
import os
from pathlib import Path
import time

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer
import yaml

from .client import interface_type, Kind, resolve_name, RosClient
from .message_definitions import message_definition
from .names import JOINT_STATES_TOPIC
from ..errors import InputError, ParameterError

PROFILE = 'ros2'
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
QOS_METADATA_KEY = 'offered_qos_profiles'
NAMESPACE = '/manip_design'
# Recorded by default beside the suite's namespace, when published.
EXTRA_TOPICS = ('/diagnostics',)
DEFAULT_WAIT_S = 10.0
# How often the graph is searched for topics that appeared since (s).
DISCOVERY_PERIOD_S = 0.5
# Deep enough for a 1 kHz stream read by a Python callback between two spins.
QUEUE_DEPTH = 1000
NANOSECONDS_PER_SECOND = 1_000_000_000


@dataclass(frozen=True)
class TopicSummary:
    """One topic of a bag: its name, type and message count."""

    name: str
    type_name: str
    count: int


@dataclass(frozen=True)
class BagSummary:
    """What an MCAP file holds, read from its summary section.

    Attributes
    ----------
    path : Path
    profile : str
        'ros2' for a ROS 2 bag.
    topics : tuple of TopicSummary
        Sorted by name.
    start_ns, end_ns : int
        Log times of the first and last message (ns since the epoch); 0 if none.
    """

    path: Path
    profile: str
    topics: tuple
    start_ns: int
    end_ns: int

    @property
    def message_count(self):
        """The number of messages of all topics."""
        return sum(topic.count for topic in self.topics)

    @property
    def duration_s(self):
        """Time from the first message to the last (s)."""
        return (self.end_ns - self.start_ns) / NANOSECONDS_PER_SECOND


def check_duration(duration_s):
    """Return a recording duration (s) checked: None (until stopped) or positive and finite.

    Raises
    ------
    ParameterError
        Otherwise.
    """
    if duration_s is None:
        return None
    if isinstance(duration_s, bool) or not isinstance(duration_s, (int, float)) or not (
            math.isfinite(duration_s) and duration_s > 0.0):
        raise ParameterError(f'the duration must be a positive finite number of seconds, '
                             f'got {duration_s!r}')
    return float(duration_s)


def check_output(path):
    """Return the output path checked: a new file in an existing folder.

    Raises
    ------
    InputError
        If it exists already, or its folder does not.
    """
    path = Path(path)
    if path.exists() or path.is_symlink():
        raise InputError(f'{path} exists already: choose a new name or remove it')
    if not path.parent.is_dir():
        raise InputError(f'cannot write {path}: the folder {path.parent} does not exist')
    return path


def qos_profiles_yaml(profiles):
    """Return publishers' QoS profiles as the YAML of rosbag2's offered_qos_profiles."""
    def duration(value):
        seconds, nanoseconds = divmod(int(value.nanoseconds), NANOSECONDS_PER_SECOND)
        return {'sec': seconds, 'nsec': nanoseconds}

    return yaml.safe_dump([{
        'history': profile.history.name.lower(),
        'depth': int(profile.depth),
        'reliability': profile.reliability.name.lower(),
        'durability': profile.durability.name.lower(),
        'deadline': duration(profile.deadline),
        'lifespan': duration(profile.lifespan),
        'liveliness': profile.liveliness.name.lower(),
        'liveliness_lease_duration': duration(profile.liveliness_lease_duration),
        'avoid_ros_namespace_conventions': bool(profile.avoid_ros_namespace_conventions),
    } for profile in profiles], sort_keys=False).strip()


class BagWriter:
    """An MCAP writer of raw CDR messages with their ROS 2 schemas.

    Parameters
    ----------
    stream : binary file
        Where the MCAP goes.
    library : str
        The writer's name, stored in the file's header.
    """

    def __init__(self, stream, library):
        self._writer = Writer(stream, compression=CompressionType.ZSTD)
        self._writer.start(profile=PROFILE, library=library)
        self._schemas = {}

    def add_topic(self, topic, type_name, qos_yaml=''):
        """Register a topic and its type; return its channel id."""
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding=SCHEMA_ENCODING,
                data=message_definition(type_name).encode('utf-8'))
        return self._writer.register_channel(
            topic=topic, message_encoding=MESSAGE_ENCODING,
            schema_id=self._schemas[type_name], metadata={QOS_METADATA_KEY: qos_yaml})

    def write(self, channel_id, data, log_time_ns, publish_time_ns, sequence=0):
        """Write one message's CDR bytes."""
        self._writer.add_message(channel_id=channel_id, log_time=log_time_ns, data=bytes(data),
                                 publish_time=publish_time_ns, sequence=sequence)

    def finish(self):
        """Write the summary section and the footer; the file is complete."""
        self._writer.finish()


class _Recorder:
    """Raw subscriptions of a client node, each message written to the bag."""

    def __init__(self, client, writer):
        self.client = client
        self.writer = writer
        self.topics = {}
        self.counts = {}

    def add(self, name, type_name):
        node = self.client.node
        profiles = [info.qos_profile for info in node.get_publishers_info_by_topic(name)]
        channel = self.writer.add_topic(name, type_name, qos_profiles_yaml(profiles))
        self.counts[name] = 0
        qos = self.client.publisher_qos(name)
        qos.depth = QUEUE_DEPTH

        def on_message(data, info):
            self.writer.write(channel, data, info['received_timestamp'],
                              info['source_timestamp'],
                              info['publication_sequence_number'] & 0xFFFFFFFF)
            self.counts[name] += 1

        node.create_subscription(interface_type(type_name), name, on_message, qos, raw=True)
        self.topics[name] = type_name

    def discover(self, wanted):
        """Subscribe to every topic of the graph that `wanted(name)` accepts and is new."""
        for name, types in self.client.node.get_topic_names_and_types():
            if name not in self.topics and wanted(name) and types:
                self.add(name, types[0])


def default_topic(name, namespace=NAMESPACE):
    """Return whether a topic is recorded by default: the suite's namespace, /diagnostics.

    Hidden topics (a name part starting with '_', such as an action's feedback and status)
    are left out, as `ros2 bag record` leaves them.
    """
    hidden = any(part.startswith('_') for part in name.split('/'))
    inside = name.startswith(namespace.rstrip('/') + '/')
    return not hidden and (inside or name in EXTRA_TOPICS)


def record(out, duration_s=None, topics=(), wait_s=DEFAULT_WAIT_S, should_stop=None,
           library='manip_design', namespace=NAMESPACE):
    """Record topics into a new MCAP file; return its BagSummary.

    Parameters
    ----------
    out : str or Path
        The file to write; it must not exist.
    duration_s : float, optional
        How long to record after the topics are found (s); None: until `should_stop` or
        Ctrl-C (KeyboardInterrupt), which end the recording with a complete file.
    topics : sequence of str
        Topics (absolute, or relative to `namespace`); each must appear within `wait_s`.
        Empty: the suite's topics (those in `namespace` and /diagnostics), once its
        joint_states stream appears, and any that appear later.
    wait_s : float
        Deadline for the topics to appear (s).
    should_stop : callable() -> bool, optional
    library : str
        The writer's name in the file's header.
    namespace : str
        The suite's namespace (absolute).

    Raises
    ------
    ParameterError
        If the duration is not positive and finite.
    InputError
        If the output exists, its folder does not, or it cannot be written.
    ClientTimeout
        If a topic does not appear within `wait_s`.
    """
    duration_s = check_duration(duration_s)
    path = check_output(out)
    names = [resolve_name(name, namespace) for name in topics]
    stream, temporary = _open_unnamed(path)
    try:
        with stream, RosClient(namespace=namespace) as client:
            writer = BagWriter(stream, library)
            recorder = _Recorder(client, writer)
            _subscribe(client, recorder, names, wait_s)
            _spin(client, recorder, duration_s, should_stop, wanted=(
                None if names else lambda name: default_topic(name, namespace)))
            writer.finish()
            stream.flush()
            _publish(stream, temporary, path)
    except BaseException:
        if temporary is not None:
            temporary.unlink(missing_ok=True)
        raise
    return bag_summary(path)


def _open_unnamed(path):
    """Open the file the recording is written to before it gets its name.

    On Linux an unnamed file in the output's folder (O_TMPFILE): a recorder killed by
    SIGKILL leaves nothing behind (a named temporary file stayed, 0 bytes, hidden). Where
    the file system cannot, a hidden name of this process's own beside the output.

    Returns
    -------
    (binary file, Path or None)
        The stream, and the temporary name (None for an unnamed file).
    """
    unnamed = getattr(os, 'O_TMPFILE', None)
    if unnamed is not None:
        try:
            descriptor = os.open(path.parent, unnamed | os.O_WRONLY, 0o644)
            return os.fdopen(descriptor, 'wb'), None
        except OSError:
            pass  # a file system without unnamed files: a named temporary file
    temporary = path.with_name(f'.{path.name}.{os.getpid()}.part')
    try:
        return open(temporary, 'xb'), temporary
    except OSError as error:
        raise InputError(f'cannot write {path}: {error.strerror}') from None


def _publish(stream, temporary, path):
    """Give the finished recording its name, atomically; never replace an existing file."""
    if temporary is None:
        # linkat(AT_SYMLINK_FOLLOW) of the descriptor's /proc entry: Python calls it only
        # with a directory descriptor (else link(), which links the /proc entry itself).
        root = os.open('/', os.O_RDONLY)
        try:
            os.link(f'/proc/self/fd/{stream.fileno()}', path, src_dir_fd=root,
                    follow_symlinks=True)
        finally:
            os.close(root)
    else:
        os.replace(temporary, path)


def _subscribe(client, recorder, names, wait_s):
    if names:
        for name in names:
            endpoint = client.find(name, [Kind.TOPIC], wait_s)
            recorder.add(endpoint.name, endpoint.type_name)
        return
    # The suite is up once its stream appears (in its namespace).
    client.find(JOINT_STATES_TOPIC, [Kind.TOPIC], wait_s)
    recorder.discover(lambda name: default_topic(name, client.namespace))


def _spin(client, recorder, duration_s, should_stop, wanted):
    started = time.monotonic()
    stop = should_stop or (lambda: False)
    try:
        while not stop():
            remaining = math.inf if duration_s is None else started + duration_s - time.monotonic()
            if remaining <= 0.0:
                return
            client.spin_until(stop, min(DISCOVERY_PERIOD_S, remaining))
            if wanted is not None:
                recorder.discover(wanted)
    except KeyboardInterrupt:
        # Ctrl-C ends a recording, which is then complete up to here.
        return


def bag_summary(path):
    """Return the BagSummary of an MCAP file, from its summary section.

    Raises
    ------
    InputError
        If the file cannot be read or is not an MCAP file with a summary.
    """
    path = Path(path)
    try:
        with open(path, 'rb') as stream:
            reader = make_reader(stream)
            header = reader.get_header()
            summary = reader.get_summary()
    except OSError as error:
        raise InputError(f'cannot read {path}: {error.strerror}') from None
    except Exception as error:  # the mcap reader's errors have no common base
        # Some of the reader's errors have no text (an empty file: an EndOfFile()).
        reason = str(error) or type(error).__name__
        raise InputError(f'{path} is not a readable MCAP file: {reason}') from None
    if summary is None or summary.statistics is None:
        raise InputError(f'{path} has no summary section: it was not finished')
    counts = summary.statistics.channel_message_counts
    topics = tuple(sorted(
        (TopicSummary(channel.topic, summary.schemas[channel.schema_id].name,
                      int(counts.get(channel_id, 0)))
         for channel_id, channel in summary.channels.items()), key=lambda topic: topic.name))
    statistics = summary.statistics
    return BagSummary(path=path, profile=header.profile, topics=topics,
                      start_ns=int(statistics.message_start_time),
                      end_ns=int(statistics.message_end_time))


def summary_text(summary):
    """Return a BagSummary as the lines `ros2 bag info` prints, roughly."""
    width = max([len(topic.name) for topic in summary.topics] + [5])
    lines = [
        f'Files:             {summary.path}',
        f'Profile:           {summary.profile}',
        f'Duration:          {summary.duration_s:.3f} s',
        f'Messages:          {summary.message_count}',
        'Topic information:',
    ]
    lines += [f'  {topic.name:<{width}}  {topic.count:>7}  {topic.type_name}'
              for topic in summary.topics]
    return '\n'.join(lines)
