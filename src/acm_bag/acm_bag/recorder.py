"""Writing bags: a streaming rosbag2/MCAP recorder core, and the repair of a killed recording.

A bag is a rosbag2 directory (``metadata.yaml`` plus one ``.mcap`` file), written
through ``rosbags.rosbag2.Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)``
with the CDR bytes exactly as they came off the wire, and each topic's full
message definition as the MCAP schema: the installed ``.msg`` text with its
comments and units, as ``ros2 bag record`` stores it
(:func:`acm_bag.typestore.message_definition`).

Crash safety. The MCAP writer collects messages in a chunk in memory and writes
the chunk (with its message index) when it holds 128 KiB; :meth:`BagRecorder.flush`
also closes the pending chunk and flushes the file, and the recorder node calls
it twice a second. After a SIGKILL the file holds every chunk flushed so far, as
complete records, but no summary, no footer and no ``metadata.yaml``: an MCAP
stream reader reads it up to the cut, and :func:`repair_bag` turns it back into
a complete bag. Memory is bounded by one chunk plus a small index entry per
chunk: nothing of the bag is kept once written.

Integrity. rosbags writes chunks without a CRC; the recorder closes every
chunk itself and fills in the CRC-32 of its content, so that readers (rosbags,
``mcap`` with ``validate_crcs``, :class:`McapScan`) detect a damaged chunk
instead of returning wrong numbers.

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
import shutil
import zlib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from mcap.records import Channel as McapChannel
from mcap.records import Chunk as McapChunk
from mcap.records import Message as McapMessage
from mcap.records import Schema as McapSchema
from mcap.stream_reader import breakup_chunk
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Reader, StoragePlugin, Writer, WriterError
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

from acm_bag.errors import (
    BagError,
    BagNotFoundError,
    CorruptBagError,
    NotABagError,
    OutputExistsError,
    UnknownTypeError,
    UnsupportedBagError,
)
from acm_bag.typestore import (
    ensure_type,
    has_header,
    header_stamp_ns,
    message_definition,
    register_definition,
)

__all__ = [
    'STAMP_MODES',
    'BagRecorder',
    'McapScan',
    'RepairResult',
    'TopicSelection',
    'mark_jazzy',
    'qos_from_values',
    'repair_bag',
]

#: How the bag timestamp of a message is chosen (see the module notes).
STAMP_MODES = ('receive', 'header')
#: Clocks of a bag's log times (custom data ``acm_tools.clock``).
CLOCKS = ('wall', 'sim')

#: A chunk is closed before it would grow past this [bytes]. Small, so that a damaged
#: byte costs little: bag-repair keeps only chunks whose CRC checks out (the records of a
#: damaged chunk may parse but their content cannot be trusted), about 0.1 s of the full
#: graph's 1.2 MB/s. rosbags' own limit is 1 MiB.
CHUNK_BYTES = 2**17

_MAGIC = b'\x89MCAP0\r\n'
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 1, 2, 3, 4, 5, 6
_OP_DATA_END = 0x0F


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
        writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        writer.set_custom_data('acm_tools.recorder', self.writer_name)
        writer.set_custom_data('acm_tools.timestamps', self.stamp)
        writer.set_custom_data('acm_tools.clock', self.clock)
        try:
            writer.open()
        except (WriterError, OSError) as exc:
            raise OutputExistsError(f'{self.path}: cannot create the bag ({exc})') from None
        storage = writer.storage
        if not all(hasattr(storage, a) for a in ('close_chunk', 'chunk', 'bio')):
            raise BagError(
                'rosbags McapWriter lacks close_chunk/chunk/bio: this rosbags '
                'version is not supported (tools/constraints.txt pins 0.11.9)'
            )
        self._writer = writer

    def close(self) -> None:
        """Write the MCAP summary and footer and ``metadata.yaml`` (the bag is complete)."""
        if self._writer is not None:
            self._close_chunk()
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
        _write_with_crc(self._writer, self._connections[topic], t_ns, data)
        self.counts[topic] += 1
        self.bytes_written += len(data)

    def flush(self) -> None:
        """Close the pending chunk and flush the file: what was written survives a crash."""
        if self._writer is None:
            return
        self._close_chunk()
        self._writer.storage.bio.flush()

    def _close_chunk(self) -> None:
        _close_chunk_with_crc(self._writer)


def _close_chunk_with_crc(writer: Writer) -> None:
    """Close the pending chunk through rosbags, then write its CRC-32 into the record."""
    storage = writer.storage
    if not storage.chunk.msgs:
        return
    crc = zlib.crc32(storage.chunk.bio.getvalue())
    storage.close_chunk()
    start = int.from_bytes(storage.chunks[-1].getvalue()[16:24], 'little')
    bio = storage.bio
    end = bio.tell()
    bio.seek(start + 9 + 24)  # opcode, length, start, end, size: then the CRC
    bio.write(crc.to_bytes(4, 'little'))
    bio.seek(end)


def _write_with_crc(writer: Writer, conn, t_ns: int, data: bytes | memoryview) -> None:
    """``writer.write``, closing the chunk first (with a CRC) when it would overflow."""
    chunk = writer.storage.chunk
    if chunk.msgs and chunk.bio.tell() + len(data) + 64 > CHUNK_BYTES:
        _close_chunk_with_crc(writer)
    writer.write(conn, t_ns, data)


# -- reading a possibly truncated MCAP ------------------------------------------
class McapScan:
    """Iterates the schemas, channels and messages of an MCAP file that may be cut short.

    Records are read in file order; chunks are checked whole (size, CRC) before
    any of their records is yielded, so a message is either complete or absent.
    Reading stops at the data-end record, or at the first record that is cut
    short or does not parse. After iteration, :attr:`good_bytes` is where the
    readable data ends, :attr:`complete` tells whether the data section ended
    properly and :attr:`problem` says why reading stopped otherwise. A chunk
    that is whole but does not check out (CRC, contents) is skipped and counted
    in :attr:`bad_records`.

    Parameters
    ----------
    path : path-like
        The ``.mcap`` file.
    """

    def __init__(self, path: os.PathLike | str) -> None:
        self.path = Path(path)
        self.size = self.path.stat().st_size
        self.good_bytes = 0
        self.complete = False
        self.problem = ''
        self.chunks = 0
        self.bad_records = 0

    def __iter__(self) -> Iterator[McapSchema | McapChannel | McapMessage]:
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


# -- repair --------------------------------------------------------------------
@dataclass(frozen=True)
class RepairResult:
    """What :func:`repair_bag` did."""

    bag: Path
    mcap: Path
    intact: bool  # the bag was complete: nothing was changed
    messages: int = 0  # messages in the repaired bag
    topics: dict[str, int] = field(default_factory=dict)
    chunks: int = 0  # complete chunks recovered
    dropped_bytes: int = 0  # unreadable bytes at the cut (0 if the data ended well)
    skipped_chunks: int = 0  # damaged chunks left out
    problem: str = ''  # what was wrong ('' if nothing)
    backup: Path | None = None  # the original MCAP, kept


def _locate_for_repair(path: Path) -> tuple[Path, Path]:
    if not path.exists():
        raise BagNotFoundError(f'{path}: no such file or directory')
    if path.is_file():
        if path.suffix != '.mcap':
            raise NotABagError(f'{path}: not a bag directory or .mcap file')
        return path.parent, path
    if (path / 'metadata.yaml').exists():
        try:
            from ruamel.yaml import YAML

            meta = YAML(typ='safe').load((path / 'metadata.yaml').read_text())
            info = meta['rosbag2_bagfile_information']
            storage = info.get('storage_identifier', '')
            files = info.get('relative_file_paths', [])
        except Exception:  # unreadable metadata is what repair is for
            storage, files = 'mcap', []
        if storage != 'mcap':
            raise UnsupportedBagError(
                f'{path}: storage {storage!r}, only MCAP bags can be repaired'
            )
        if len(files) == 1 and (path / Path(files[0]).name).is_file():
            return path, path / Path(files[0]).name
    mcaps = sorted(p for p in path.glob('*.mcap') if p.is_file())
    if not mcaps:
        if list(path.glob('*.db3')):
            raise UnsupportedBagError(f'{path}: a sqlite3 bag; only MCAP bags can be repaired')
        raise NotABagError(f'{path}: not a bag (no .mcap file)')
    if len(mcaps) > 1:
        raise UnsupportedBagError(
            f'{path}: holds {len(mcaps)} .mcap files; repair one with bag-repair {mcaps[0]}'
        )
    return path, mcaps[0]


def _bag_is_intact(bag: Path, mcap: Path) -> bool:
    if not (bag / 'metadata.yaml').exists():
        return False
    try:
        reader = Reader(bag)
        reader.open()
        reader.close()
    except Exception:  # whatever rosbags trips over, the bag needs repair
        return False
    scan = McapScan(mcap)
    for _ in scan:
        pass
    return scan.complete and not scan.bad_records


def repair_bag(path: os.PathLike | str, *, backup: bool = True) -> RepairResult:
    """Make a complete bag of one whose recorder was killed.

    Every complete record of the MCAP file is copied, in file order and with
    its log time, into a new MCAP (summary, indexes, footer) written through
    rosbags under a temporary name; then the new file replaces the old one and
    ``metadata.yaml`` is written from the content. A bag that opens cleanly is
    left as it is.

    Parameters
    ----------
    path : path-like
        The bag directory (or its ``.mcap`` file).
    backup : bool
        Keep the original file as ``<name>.mcap.orig`` (unless one exists).

    Raises
    ------
    BagError
        Not a bag, no readable data, or a channel whose type cannot be defined.
    """
    bag, mcap = _locate_for_repair(Path(path))
    if _bag_is_intact(bag, mcap):
        return RepairResult(bag=bag, mcap=mcap, intact=True)
    for stale in bag.glob('.repair-*'):  # left by a repair that was itself killed
        shutil.rmtree(stale, ignore_errors=True)
    tmp_root = bag / f'.repair-{os.getpid()}'
    writer = Writer(tmp_root / mcap.stem, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.set_custom_data('acm_tools.repaired', 'bag-repair')
    store = get_typestore(Stores.ROS2_JAZZY)
    scan = McapScan(mcap)
    schemas: dict[int, McapSchema] = {}
    conns: dict[int, object] = {}
    counts: dict[str, int] = {}
    try:
        writer.open()
        for rec in scan:
            if isinstance(rec, McapSchema):
                schemas[rec.id] = rec
            elif isinstance(rec, McapChannel) and rec.id not in conns:
                conns[rec.id] = _add_channel(writer, store, rec, schemas.get(rec.schema_id), mcap)
                counts.setdefault(rec.topic, 0)
            elif isinstance(rec, McapMessage):
                conn = conns.get(rec.channel_id)
                if conn is None:
                    raise CorruptBagError(
                        f'{mcap}: message on channel {rec.channel_id}, which was never defined'
                    )
                _write_with_crc(writer, conn, rec.log_time, rec.data)
                counts[conn.topic] += 1
        if scan.good_bytes <= 8:
            raise CorruptBagError(f'{mcap}: {scan.problem}')
        if not conns:
            raise CorruptBagError(f'{mcap}: no complete chunk to recover ({scan.problem})')
        _close_chunk_with_crc(writer)
        writer.close()
    except BaseException:
        if writer.storage is not None:
            writer.abort()
        shutil.rmtree(tmp_root, ignore_errors=True)
        raise
    kept = None
    orig = mcap.with_name(mcap.name + '.orig')
    if backup and not orig.exists():
        try:
            os.link(mcap, orig)  # the old inode stays as the backup: no copy
        except OSError:
            shutil.copy2(mcap, orig)
        kept = orig
    new_dir = tmp_root / mcap.stem
    os.replace(new_dir / mcap.name, mcap)
    mark_jazzy(new_dir)
    os.replace(new_dir / 'metadata.yaml', bag / 'metadata.yaml')
    shutil.rmtree(tmp_root, ignore_errors=True)
    return RepairResult(
        bag=bag,
        mcap=mcap,
        intact=False,
        messages=sum(counts.values()),
        topics=counts,
        chunks=scan.chunks,
        dropped_bytes=0 if scan.complete else scan.size - scan.good_bytes,
        skipped_chunks=scan.bad_records,
        problem=scan.problem,
        backup=kept,
    )


def _add_channel(
    writer: Writer, store: Typestore, channel: McapChannel, schema: McapSchema | None, mcap: Path
):
    if schema is None or not schema.data:
        raise UnknownTypeError(f'{mcap}: topic {channel.topic} has no stored message definition')
    text = schema.data.decode('utf-8', errors='replace')
    register_definition(store, schema.name, text, encoding=schema.encoding)
    try:
        rihs01 = store.hash_rihs01(schema.name)
    except Exception:  # a definition rosbags can store but not hash
        raise UnknownTypeError(f'{mcap}: cannot hash the definition of {schema.name}') from None
    try:
        qos = parse_qos(channel.metadata.get('offered_qos_profiles', '') or [])
    except Exception:  # damaged QoS text: the messages matter more
        qos = []
    return writer.add_connection(
        channel.topic,
        schema.name,
        msgdef=text,
        rihs01=rihs01,
        serialization_format=channel.message_encoding,
        offered_qos_profiles=qos,
    )
