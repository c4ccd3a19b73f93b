"""Writing bags: a streaming rosbag2/MCAP recorder core, and the scan of a killed recording.

A bag is a rosbag2 directory (``metadata.yaml`` plus one ``.mcap`` file), written
by :func:`bag_writer`: ``rosbags.rosbag2.Writer`` (version 9, the ``metadata.yaml``)
on a storage of the ``mcap`` library's own writer (:class:`McapStorage`: its chunks,
message indexes, CRCs and summary), with the CDR bytes exactly as they came off the
wire, and each topic's full message definition as the MCAP schema: the installed
``.msg`` text with its comments and units, as ``ros2 bag record`` stores it
(:func:`acm_bag.typestore.message_definition`).

Crash safety. The MCAP writer collects messages in a chunk in memory and writes
the chunk (with its message index) once it holds :data:`CHUNK_BYTES`;
:meth:`BagRecorder.flush` also closes the pending chunk and flushes the file
(``mcap.writer.Writer.flush``), and the recorder node calls it twice a second.
After a SIGKILL the file holds every chunk flushed so far, as complete records,
but no summary, no footer and no ``metadata.yaml``: an MCAP stream reader reads it
up to the cut, :class:`McapScan` reads it record by record, and
:func:`acm_bag.repair.repair_bag` turns it back into a complete bag. Memory is
bounded by one chunk plus a small index entry per chunk: nothing of the bag is kept
once written.

Integrity. Every chunk carries the CRC-32 of its content (the ``mcap`` writer's
``enable_crcs``), so that readers (rosbags, ``mcap`` with ``validate_crcs``,
:class:`McapScan`) detect a damaged chunk instead of returning wrong numbers.

Timestamps. The bag's timestamp of a message (MCAP ``log_time``, what ``ros2 bag
play`` paces by) is its receive time on the recorder's ROS clock, as ``ros2 bag
record`` does (sim time when the recorder runs with ``use_sim_time``). The
graph's own time of each message stays inside the message (``header.stamp``,
window and sample times) and is what replay and report use. ``stamp='header'``
writes the header stamp instead where a message has one (deterministic across
runs, but mixed with receive times for headerless topics such as ``/clock``).
"""

from __future__ import annotations

import contextlib
import io
import os
import re
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from importlib.metadata import version as package_version
from pathlib import Path
from typing import ClassVar

from mcap.records import Channel as McapChannel
from mcap.records import Chunk as McapChunk
from mcap.records import Message as McapMessage
from mcap.records import Schema as McapSchema
from mcap.stream_reader import CRCValidationError, breakup_chunk
from mcap.writer import CompressionType
from mcap.writer import Writer as McapFileWriter
from rosbags.interfaces import (
    Connection,
    MessageDefinitionFormat,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import CompressionMode, StoragePlugin, Writer, WriterError
from rosbags.typesys.store import Typestore

from acm_bag.errors import BagError, OutputExistsError
from acm_bag.typestore import (
    ensure_type,
    has_header,
    header_stamp_ns,
    message_definition,
)

__all__ = [
    'STAMP_MODES',
    'BagRecorder',
    'DamagedChunk',
    'McapScan',
    'McapStorage',
    'TopicSelection',
    'bag_writer',
    'mark_jazzy',
    'qos_from_values',
]

#: How the bag timestamp of a message is chosen (see the module notes).
STAMP_MODES = ('receive', 'header')
#: Clocks of a bag's log times (custom data ``acm_tools.clock``).
CLOCKS = ('wall', 'sim')

#: A chunk is closed once it holds this much [bytes] (the ``mcap`` writer's
#: ``chunk_size``: the message that reaches it is the chunk's last). Small, so that a
#: damaged byte costs little: bag-repair keeps only chunks whose CRC checks out (the records
#: of a damaged chunk may parse but their content cannot be trusted; ``--salvage`` keeps
#: those that decode, unverified), about 0.1 s of the full graph's 1.2 MB/s. The writers'
#: own default is 1 MiB.
CHUNK_BYTES = 2**17

_MAGIC = b'\x89MCAP0\r\n'
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 1, 2, 3, 4, 5, 6
_OP_DATA_END = 0x0F
#: The smallest body of each record a chunk holds [bytes] (the fixed fields, empty strings).
_MIN_BODY = {_OP_SCHEMA: 14, _OP_CHANNEL: 16, _OP_MESSAGE: 22}
#: Fields of a chunk record before its data: start, end, size, CRC, compression, data length.
_CHUNK_HEAD = 8 + 8 + 8 + 4 + 4 + 8


#: Topics of ROS itself that a default recording leaves out (``--all`` records them).
ROS_INTERNAL_TOPICS = frozenset({'/rosout', '/parameter_events'})


@dataclass(frozen=True)
class TopicSelection:
    """Which discovered topics a recording takes.

    With neither ``topics`` nor ``regex``, every topic except ROS's own
    (``/rosout``, ``/parameter_events`` and hidden names, a part starting with
    ``_``); with either, the named topics and those the regex matches in full;
    ``all`` takes every topic there is.
    """

    topics: tuple[str, ...] = ()
    regex: str | None = None
    all: bool = False

    def __post_init__(self) -> None:
        if self.regex is not None:
            try:
                re.compile(self.regex)
            except re.error as exc:
                raise BagError(
                    f'--regex {self.regex!r} is not a regular expression ({exc})'
                ) from None

    def matches(self, topic: str) -> bool:
        if self.all:
            return True
        if self.topics or self.regex is not None:
            return topic in self.topics or (
                self.regex is not None and re.fullmatch(self.regex, topic) is not None
            )
        hidden = any(part.startswith('_') for part in topic.split('/'))
        return topic not in ROS_INTERNAL_TOPICS and not hidden


def qos_from_values(
    *,
    history: int,
    depth: int,
    reliability: int,
    durability: int,
    deadline_ns: int,
    lifespan_ns: int,
    liveliness: int,
    liveliness_lease_ns: int,
    avoid_ros_namespace_conventions: bool,
) -> Qos:
    """A rosbags :class:`~rosbags.interfaces.Qos` from the rmw enum values and durations.

    Parameters
    ----------
    history, reliability, durability, liveliness : int
        rmw enum values (the same numbering as rclpy's policies and rosbags' enums).
    depth : int
        History depth [messages].
    deadline_ns, lifespan_ns, liveliness_lease_ns : int
        Durations [ns]; the rmw "infinite" is ``2**63 - 1``.
    avoid_ros_namespace_conventions : bool
        As in the QoS profile.
    """

    def enum(cls, value):
        try:
            return cls(int(value))
        except ValueError:
            return cls.UNKNOWN

    def dur(ns: int) -> QosTime:
        ns = max(0, int(ns))
        return QosTime(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)

    return Qos(
        history=enum(QosHistory, history),
        depth=int(depth),
        reliability=enum(QosReliability, reliability),
        durability=enum(QosDurability, durability),
        deadline=dur(deadline_ns),
        lifespan=dur(lifespan_ns),
        liveliness=enum(QosLiveliness, liveliness),
        liveliness_lease_duration=dur(liveliness_lease_ns),
        avoid_ros_namespace_conventions=bool(avoid_ros_namespace_conventions),
    )


def mark_jazzy(bag: Path) -> None:
    """Say ``ros_distro: jazzy`` in a bag's ``metadata.yaml``, as rosbag2 on Jazzy writes it.

    rosbags names itself there; readers that go by the distribution (``ros2 bag info``)
    expect the ROS one the messages were serialized by, and they were by Jazzy's rclpy.
    """
    meta = Path(bag) / 'metadata.yaml'
    try:
        text = meta.read_text(encoding='utf-8')
    except OSError:
        return
    new = text.replace('ros_distro: rosbags', 'ros_distro: jazzy')
    if new != text:
        meta.write_text(new, encoding='utf-8')


class McapStorage:
    """rosbags' rosbag2 storage interface on the ``mcap`` library's writer.

    ``rosbags.rosbag2.Writer`` keeps the bag's connections, counts and ``metadata.yaml``;
    this storage writes the ``.mcap`` file through ``mcap.writer.Writer`` (uncompressed
    chunks of :data:`CHUNK_BYTES` with their CRCs and message indexes, the summary, and
    rosbag2's ``rosbag2`` metadata record), so that no private part of either library is
    touched. Schemas and channels go into the chunk of their first message, as rosbag2's
    own MCAP storage does, so that a cut file still defines what it holds.
    """

    def __init__(self, path: Path, compression: CompressionMode) -> None:
        if compression != CompressionMode.NONE:
            raise BagError(f'{path}: the recorder writes uncompressed chunks only')
        self.path = path / f'{path.name}.mcap'
        self._file = self.path.open('xb')
        self._mcap = McapFileWriter(
            self._file,
            chunk_size=CHUNK_BYTES,
            compression=CompressionType.NONE,
            enable_crcs=True,
        )
        self._mcap.start(profile='ros2', library=f'acm_bag, mcap-{package_version("mcap")}')
        self._schemas: dict[str, int] = {}
        self._channels: dict[int, int] = {}  # rosbags connection id -> MCAP channel id

    def add_msgtype(self, connection: Connection) -> None:
        """Register the connection's message definition as an MCAP schema."""
        msgdef = connection.msgdef
        encoding = 'ros2msg' if msgdef.format == MessageDefinitionFormat.MSG else 'ros2idl'
        self._schemas[connection.msgtype] = self._mcap.register_schema(
            connection.msgtype, encoding, msgdef.data.encode('utf-8')
        )

    def add_connection(self, connection: Connection, offered_qos_profiles: str) -> None:
        """Register the connection's topic as an MCAP channel with its QoS (rosbag2's way)."""
        self._channels[connection.id] = self._mcap.register_channel(
            connection.topic,
            connection.ext.serialization_format,
            self._schemas[connection.msgtype],
            {'offered_qos_profiles': offered_qos_profiles},
        )

    def write(self, connection: Connection, timestamp: int, data: bytes | memoryview) -> None:
        """One message, with ``timestamp`` [ns] as its log and publish time."""
        self._mcap.add_message(
            self._channels[connection.id], log_time=timestamp, data=data, publish_time=timestamp
        )

    def flush(self) -> None:
        """Close the pending chunk and flush the file."""
        self._mcap.flush()

    def close(self, version: int, metadata: str) -> None:
        """The ``rosbag2`` metadata record, the summary and the footer; the file is closed."""
        del version  # (in ``metadata``)
        self._mcap.add_metadata('rosbag2', {'serialized_metadata': metadata})
        self._mcap.finish()
        self._file.close()

    def abort(self) -> None:
        """Close the file as it is (no summary)."""
        self._file.close()


class _BagWriter(Writer):
    STORAGE_PLUGINS: ClassVar = {StoragePlugin.MCAP: McapStorage}


def bag_writer(path: os.PathLike | str) -> Writer:
    """A rosbags ``Writer`` (rosbag2 version 9) of a new bag at ``path`` on :class:`McapStorage`.

    Its ``storage`` (once open) is the :class:`McapStorage`, whose :meth:`~McapStorage.flush`
    closes the pending chunk.
    """
    return _BagWriter(Path(path), version=9, storage_plugin=StoragePlugin.MCAP)


class BagRecorder:
    """Streams serialized messages into a new rosbag2 bag in MCAP storage.

    Parameters
    ----------
    path : path-like
        The bag directory to create; it must not exist.
    typestore : rosbags Typestore
        Knows every type that will be added (see
        :func:`acm_bag.typestore.project_typestore`); unknown types are
        registered from their installed package when added.
    stamp : {'receive', 'header'}
        Which time becomes the bag timestamp (module notes).
    writer_name : str
        Stored in the bag's custom data as ``acm_tools.recorder``.
    clock : {'wall', 'sim'}
        The clock of the log times, stored as ``acm_tools.clock``: ``'sim'``
        when the recorder runs on the graph's sim time (``record --sync``), so
        that readers know the log times measure no wall-clock delay.

    Raises
    ------
    OutputExistsError
        From :meth:`open`, when ``path`` exists.
    """

    def __init__(
        self,
        path: os.PathLike | str,
        *,
        typestore: Typestore,
        stamp: str = 'receive',
        writer_name: str = 'acm_tools record',
        clock: str = 'wall',
    ) -> None:
        if stamp not in STAMP_MODES:
            raise BagError(f'stamp mode {stamp!r} is not one of {STAMP_MODES}')
        if clock not in CLOCKS:
            raise BagError(f'clock {clock!r} is not one of {CLOCKS}')
        self.clock = clock
        self.path = Path(path)
        self.typestore = typestore
        self.stamp = stamp
        self.writer_name = writer_name
        self._writer: Writer | None = None
        self._connections: dict = {}
        self._header: dict[str, bool] = {}
        self.counts: dict[str, int] = {}
        self.bytes_written = 0

    # -- lifecycle -------------------------------------------------------------
    def open(self) -> None:
        """Create the bag directory and the MCAP file."""
        if self.path.exists():
            raise OutputExistsError(f'{self.path}: exists already; choose a new bag directory')
        writer = bag_writer(self.path)
        writer.set_custom_data('acm_tools.recorder', self.writer_name)
        writer.set_custom_data('acm_tools.timestamps', self.stamp)
        writer.set_custom_data('acm_tools.clock', self.clock)
        try:
            writer.open()
        except (WriterError, OSError) as exc:
            raise OutputExistsError(f'{self.path}: cannot create the bag ({exc})') from None
        self._writer = writer

    def close(self) -> None:
        """Write the MCAP summary and footer and ``metadata.yaml`` (the bag is complete)."""
        if self._writer is not None:
            writer, self._writer = self._writer, None
            writer.close()
            mark_jazzy(self.path)

    def __enter__(self) -> BagRecorder:
        self.open()
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    # -- topics and messages ---------------------------------------------------
    def has_topic(self, topic: str) -> bool:
        return topic in self._connections

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())

    def add_topic(self, topic: str, msgtype: str, *, offered_qos: Sequence[Qos] = ()) -> None:
        """Add a topic (its full definition, comments included, goes into the MCAP schema).

        Raises
        ------
        UnknownTypeError
            ``msgtype`` is neither in the typestore nor in an installed package.
        """
        if self._writer is None:
            raise BagError(f'{self.path}: bag is not open')
        if topic in self._connections:
            return
        ensure_type(self.typestore, msgtype)
        self._connections[topic] = self._writer.add_connection(
            topic,
            msgtype,
            msgdef=message_definition(self.typestore, msgtype),
            rihs01=self.typestore.hash_rihs01(msgtype),
            offered_qos_profiles=list(offered_qos),
        )
        self._header[topic] = has_header(self.typestore, msgtype)
        self.counts[topic] = 0

    def write(self, topic: str, receive_ns: int, data: bytes | memoryview) -> None:
        """Write one serialized message received at ``receive_ns`` [ns] on ``topic``."""
        t_ns = int(receive_ns)
        if self.stamp == 'header' and self._header[topic]:
            with contextlib.suppress(ValueError):  # too short for a stamp: keep receive time
                t_ns = header_stamp_ns(data)
        self._writer.write(self._connections[topic], t_ns, data)
        self.counts[topic] += 1
        self.bytes_written += len(data)

    def flush(self) -> None:
        """Close the pending chunk and flush the file: what was written survives a crash."""
        if self._writer is None:
            return
        self._writer.storage.flush()


# -- reading a possibly truncated MCAP ------------------------------------------
@dataclass(frozen=True)
class DamagedChunk:
    """A chunk whose CRC fails or that does not parse, walked record by record.

    The walk frames each record of the (uncompressed) chunk data by its opcode
    byte and uint64 little-endian length, as the mcap library's record reader
    does, and parses it on its own: a record that does not parse is left out,
    the walk goes on behind it. It stops at the first record whose opcode is not
    one a chunk holds or whose length runs past the chunk's end: what follows
    cannot be framed. No checksum vouches for any of these records.
    """

    offset: int  # where the chunk record starts in the file [bytes]
    problem: str  # why the chunk is damaged: 'CRC mismatch' or 'does not parse (...)'
    start_ns: int  # the chunk's own message_start_time [ns]
    end_ns: int  # the chunk's own message_end_time [ns]
    records: tuple[McapSchema | McapChannel | McapMessage, ...] = ()  # those that parse
    messages: int = 0  # message records framed, parsed or not
    stop: str = ''  # why the walk stopped before the chunk's end ('' if it did not)


def _walk_chunk(body: bytes, *, offset: int, problem: str) -> DamagedChunk:
    """Walk the records of a damaged chunk record's ``body`` (see :class:`DamagedChunk`)."""
    from mcap.data_stream import ReadDataStream

    def u64(at: int) -> int:
        return int.from_bytes(body[at : at + 8], 'little')

    if len(body) < _CHUNK_HEAD:
        return DamagedChunk(offset, problem, 0, 0, stop='the chunk header is cut short')
    start_ns, end_ns = u64(0), u64(8)
    if int.from_bytes(body[28:32], 'little') != 0:  # a compression name: not walkable
        why = 'the chunk is compressed (or its header damaged)'
        return DamagedChunk(offset, problem, start_ns, end_ns, stop=why)
    data = memoryview(body)[_CHUNK_HEAD:]  # framed by the chunk record's own length
    records: list[McapSchema | McapChannel | McapMessage] = []
    messages, pos, stop = 0, 0, ''
    while pos < len(data):
        if len(data) - pos < 9:
            stop = f'the last {len(data) - pos} bytes are too short for a record'
            break
        op, length = data[pos], int.from_bytes(data[pos + 1 : pos + 9], 'little')
        if op not in _MIN_BODY or not _MIN_BODY[op] <= length <= len(data) - pos - 9:
            at = offset + 9 + _CHUNK_HEAD + pos
            stop = f'the record at byte {at} cannot be framed (opcode {op}, length {length})'
            break
        stream = ReadDataStream(io.BytesIO(data[pos + 9 : pos + 9 + length]))
        pos += 9 + length
        if op == _OP_MESSAGE:
            messages += 1
        try:
            if op == _OP_SCHEMA:
                rec: McapSchema | McapChannel | McapMessage = McapSchema.read(stream)
            elif op == _OP_CHANNEL:
                rec = McapChannel.read(stream)
            else:
                rec = McapMessage.read(stream, length)
        except Exception:  # a damaged field inside a framed record: leave it out
            continue
        if stream.count == length:  # a string length that points elsewhere does not
            records.append(rec)
    return DamagedChunk(offset, problem, start_ns, end_ns, tuple(records), messages, stop)


class McapScan:
    """Iterates the schemas, channels and messages of an MCAP file that may be cut short.

    Records are read in file order; chunks are checked whole (size, CRC) before
    any of their records is yielded, so a message is either complete or absent.
    Reading stops at the data-end record, or at the first record that is cut
    short or does not parse. After iteration, :attr:`good_bytes` is where the
    readable data ends, :attr:`complete` tells whether the data section ended
    properly and :attr:`problem` says why reading stopped otherwise. A chunk
    that is whole but does not check out (CRC, contents) is skipped and counted
    in :attr:`bad_records`; with ``walk_damaged``, it is yielded instead, at its
    place in the file, as a :class:`DamagedChunk` that holds its records as a
    record-by-record walk finds them (unverified).

    Parameters
    ----------
    path : path-like
        The ``.mcap`` file.
    walk_damaged : bool
        Yield a :class:`DamagedChunk` for each damaged chunk.
    """

    def __init__(self, path: os.PathLike | str, *, walk_damaged: bool = False) -> None:
        self.path = Path(path)
        self.size = self.path.stat().st_size
        self.walk_damaged = walk_damaged
        self.good_bytes = 0
        self.complete = False
        self.problem = ''
        self.chunks = 0
        self.bad_records = 0

    def __iter__(self) -> Iterator[McapSchema | McapChannel | McapMessage | DamagedChunk]:
        from mcap.data_stream import ReadDataStream

        with self.path.open('rb') as f:
            if f.read(8) != _MAGIC:
                self.problem = 'not an MCAP file (bad magic)'
                return
            self.good_bytes = 8
            while True:
                head = f.read(9)
                if len(head) < 9:
                    self.problem = 'cut short at the end of a record' if head else 'no footer'
                    return
                op, length = head[0], int.from_bytes(head[1:], 'little')
                if length > self.size - f.tell():
                    self.problem = f'record at byte {self.good_bytes} is cut short'
                    return
                body = f.read(length)
                records: list | None
                try:
                    records = self._records(op, body, ReadDataStream)
                except Exception as exc:  # any parse failure means damaged data
                    self.bad_records += 1
                    self.problem = (
                        f'record at byte {self.good_bytes} does not parse ({type(exc).__name__})'
                    )
                    if op != _OP_CHUNK:
                        return
                    records = []  # a damaged chunk is skipped; its neighbours are fine
                    if self.walk_damaged:
                        why = (
                            'CRC mismatch'
                            if isinstance(exc, CRCValidationError)
                            else f'does not parse ({type(exc).__name__})'
                        )
                        records = [_walk_chunk(body, offset=self.good_bytes, problem=why)]
                self.good_bytes = f.tell()
                if records is None:
                    self.complete = True
                    return
                yield from records

    def _records(self, op: int, body: bytes, stream_cls) -> list | None:
        if op in (_OP_DATA_END, _OP_FOOTER):
            return None
        if op == _OP_CHUNK:
            chunk = McapChunk.read(stream_cls(io.BytesIO(body)))
            out = breakup_chunk(chunk, validate_crc=True)
            if chunk.compression == '' and len(chunk.data) != chunk.uncompressed_size:
                raise ValueError('chunk size mismatch')
            self.chunks += 1
            return [r for r in out if isinstance(r, McapSchema | McapChannel | McapMessage)]
        if op == _OP_SCHEMA:
            return [McapSchema.read(stream_cls(io.BytesIO(body)))]
        if op == _OP_CHANNEL:
            return [McapChannel.read(stream_cls(io.BytesIO(body)))]
        if op == _OP_MESSAGE:
            return [McapMessage.read(stream_cls(io.BytesIO(body)), len(body))]
        if op == _OP_HEADER:
            return []
        return []
