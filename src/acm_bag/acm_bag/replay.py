"""Reading bags, and cutting them into the graph's blocks for replay. No rclpy here.

:class:`BagSource` opens a rosbag2 bag in MCAP storage after checking that it is
one (one clear :class:`~acm_bag.errors.BagError` line otherwise), and
streams its messages in bag-time order, a chunk at a time, never the whole bag.
Its typestore is built from the definitions stored in the bag.

Replay re-creates the graph's blocks from the data, not from the bag
timestamps (receive times, which jitter): each message is placed by its graph
time, ``header.stamp`` (block end for the graph's block messages; the bag
timestamp for a type without a header), into the block whose window
``(start, end]`` contains it. The windows are those of ``/engine/cas`` (one
PulseTrain per block of the time source that recorded the bag), or a fixed
grid of ``block_ns`` aligned to multiples of it. Messages arrive in bag order
with some disorder across topics, so :class:`BlockAssembler` keeps a
look-ahead of 50 blocks before it closes a block; within a block the messages
keep their bag order. The same bag therefore always gives the same blocks with
the same messages in the same order.
"""

from __future__ import annotations

import heapq
import os
from collections import deque
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from rosbags.rosbag2 import Reader
from ruamel.yaml import YAML

from acm_bag.errors import (
    BagError,
    BagNotFoundError,
    CorruptBagError,
    MissingTopicError,
    NotABagError,
    UnknownTypeError,
    UnsupportedBagError,
)
from acm_bag.mcap_file import McapFileReader
from acm_bag.typestore import bag_typestore, decode_cdr, has_header, header_stamp_ns

__all__ = [
    'BLOCK_TOPIC',
    'NEVER_REPLAYED',
    'VEHICLE_TOPICS',
    'BagMessage',
    'BagSource',
    'BagTopic',
    'Block',
    'BlockAssembler',
    'WallPacer',
    'find_bag',
    'iter_blocks',
    'parse_remaps',
    'progress_line',
    'select_topics',
]

#: What a vehicle bag holds and a replay publishes by default (docs/design.md, the graph contract).
VEHICLE_TOPICS = (
    '/engine/cas',
    '/engine/cam',
    '/lab/engine_displacement',
    '/vehicle/engine_state',
)

#: Topics a replay never re-publishes: the time source makes its own.
NEVER_REPLAYED = ('/clock', '/sim/block_done')

#: The topic whose windows define the blocks.
BLOCK_TOPIC = '/engine/cas'

_LOOKAHEAD_BLOCKS = 50


@dataclass(frozen=True)
class BagTopic:
    """One topic of a bag."""

    name: str
    msgtype: str
    count: int
    offered_qos: tuple = ()


@dataclass(frozen=True)
class BagMessage:
    """One message of a bag: serialized CDR bytes with the bag timestamp [ns]."""

    topic: str
    msgtype: str
    log_time_ns: int
    data: bytes
    index: int  # position among the messages read, from 0


def find_bag(path: os.PathLike | str) -> tuple[Path, dict]:
    """Check that ``path`` is a rosbag2 bag in MCAP storage; return its folder and metadata.

    A plain ``.mcap`` file with no ``metadata.yaml`` beside it is taken as it is (its
    path and a minimal metadata), read by :class:`acm_bag.mcap_file.McapFileReader`.

    Raises
    ------
    BagNotFoundError, NotABagError, UnsupportedBagError, CorruptBagError
        With one line naming the path and the problem.
    """
    p = Path(path)
    if not p.exists():
        raise BagNotFoundError(f'{p}: no such file or directory')
    if p.is_file():
        if p.suffix == '.db3':
            raise UnsupportedBagError(
                f'{p}: a sqlite3 bag file; these tools read MCAP bags '
                f'only (ros2 bag convert makes one)'
            )
        if p.suffix == '.mcap' and (p.parent / 'metadata.yaml').exists():
            p = p.parent
        elif p.suffix == '.mcap':  # a plain MCAP file: its own summary says what it holds
            return p, {'relative_file_paths': [p.name], 'custom_data': {}}
        else:
            raise NotABagError(f'{p}: not a bag (a rosbag2 bag is a directory with metadata.yaml)')
    meta_path = p / 'metadata.yaml'
    if not meta_path.exists():
        if any(p.glob('*.mcap')):
            raise CorruptBagError(
                f'{p}: no metadata.yaml (was the recording interrupted?); run bag-repair {p}'
            )
        if any(p.glob('*.db3')):
            raise UnsupportedBagError(f'{p}: a sqlite3 bag; these tools read MCAP bags only')
        raise NotABagError(f'{p}: not a rosbag2 bag (no metadata.yaml)')
    try:
        meta = YAML(typ='safe').load(meta_path.read_text(encoding='utf-8'))
        info = meta['rosbag2_bagfile_information']
        storage = info['storage_identifier']
        files = [Path(f).name for f in info['relative_file_paths']]
    except Exception as exc:  # any YAML or structure problem: the metadata is unusable
        raise CorruptBagError(
            f'{meta_path}: not rosbag2 metadata ({type(exc).__name__}); bag-repair {p} rewrites it'
        ) from None
    if storage != 'mcap':
        raise UnsupportedBagError(
            f'{p}: storage {storage!r}; these tools read MCAP bags only '
            f'(ros2 bag convert makes one)'
        )
    for f in files:
        if not (p / f).is_file():
            raise CorruptBagError(f'{p / f}: listed in metadata.yaml but missing')
    return p, info


class BagSource:
    """A bag opened for streaming reads.

    Parameters
    ----------
    path : path-like
        The bag directory (or its ``.mcap`` file), or a plain ``.mcap`` file.

    Attributes
    ----------
    topics : dict of str to BagTopic
    start_ns, end_ns : int
        Bag time of the first message and just after the last [ns].
    typestore : rosbags Typestore
        Built from the bag's stored definitions (installed packages fill gaps).
    custom_data : dict of str to str
        The ``custom_data`` of ``metadata.yaml`` (the recorder's
        ``acm_tools.clock``: ``'sim'`` or ``'wall'`` log times).
    namespace : str
        ``''``, or one ACM's namespace (``'/front'``) in a bag of several: its topics
        (``/front/lab/transmitted_force``) are then read under their root names
        (``/lab/transmitted_force``), in place of any root topic of that name.
    """

    def __init__(self, path: os.PathLike | str, *, namespace: str = '') -> None:
        self.path, info = find_bag(path)
        folder = self.path.parent if self.path.is_file() else self.path
        self.files = [folder / Path(f).name for f in info['relative_file_paths']]
        custom = info.get('custom_data') or {}
        self.custom_data = (
            {str(k): str(v) for k, v in custom.items()} if isinstance(custom, dict) else {}
        )
        plain = self.path.is_file()
        self._repair = f'bag-repair {folder}'  # (a plain file's folder becomes its bag)
        self._reader = McapFileReader(self.path) if plain else Reader(self.path)
        try:
            self._reader.open()
        except BagError:
            raise
        except Exception as exc:  # a damaged file fails in many ways inside rosbags or mcap
            raise CorruptBagError(
                f'{self.files[0] if self.files else self.path}: truncated or '
                f'damaged ({_one_line(exc)}); {self._repair} may recover it'
            ) from None
        self.topics: dict[str, BagTopic] = {}
        definitions: dict[str, tuple[str, str]] = {}
        for conn in self._reader.connections:
            old = self.topics.get(conn.topic)
            if old is not None and old.msgtype != conn.msgtype:
                raise UnsupportedBagError(
                    f'{self.path}: topic {conn.topic} has two types, '
                    f'{old.msgtype} and {conn.msgtype}'
                )
            self.topics[conn.topic] = BagTopic(
                conn.topic,
                conn.msgtype,
                conn.msgcount + (old.count if old else 0),
                tuple(getattr(conn.ext, 'offered_qos_profiles', ()) or ()),
            )
            fmt = getattr(conn.msgdef.format, 'name', '').upper()
            encoding = 'ros2idl' if fmt == 'IDL' else 'ros2msg'
            if conn.msgdef.data or conn.msgtype not in definitions:
                definitions[conn.msgtype] = (encoding, conn.msgdef.data)
        self.typestore = bag_typestore(definitions)
        self.namespace = namespace.rstrip('/')
        self._stored: dict[str, str] = {}  # a topic's name as read -> as stored
        if self.namespace:
            if not self.namespace.startswith('/'):
                raise MissingTopicError(f'{self.path}: namespace {namespace!r}: expected /NAME')
            inside = [t for t in self.topics if t.startswith(self.namespace + '/')]
            if not inside:
                raise MissingTopicError(f'{self.path}: no topic under namespace {self.namespace}')
            for t in inside:
                shown = t[len(self.namespace) :]
                self._stored[shown] = t
                self.topics[shown] = replace(self.topics.pop(t), name=shown)
        self._shown = {v: k for k, v in self._stored.items()}
        self._installed_matches: dict[str, bool] = {}  # see decode_cdr
        self.message_count = self._reader.message_count
        self.start_ns = self._reader.start_time if self.message_count else 0
        self.end_ns = self._reader.end_time if self.message_count else 0

    @property
    def duration_ns(self) -> int:
        return max(0, self.end_ns - self.start_ns)

    def close(self) -> None:
        if self._reader.is_open:
            self._reader.close()

    def __enter__(self) -> BagSource:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def require(self, topics: Iterable[str], *, why: str = '') -> None:
        """Raise :class:`MissingTopicError` naming the topics of ``topics`` the bag lacks."""
        missing = [t for t in topics if t not in self.topics]
        if missing:
            reason = f' ({why})' if why else ''
            raise MissingTopicError(f'{self.path}: no {", ".join(missing)} in the bag{reason}')

    def require_type(self, topic: str, msgtype: str) -> None:
        """Raise :class:`UnknownTypeError` when ``topic`` is not of ``msgtype``."""
        have = self.topics[topic].msgtype
        if have != msgtype:
            raise UnknownTypeError(
                f'{self.path}: {topic} has type {have}, this tool reads {msgtype}'
            )

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
        """Messages of ``topics`` (all when None) in bag-time order, streamed.

        Raises
        ------
        CorruptBagError
            A chunk of the MCAP cannot be read.
        """
        if topics is None:
            wanted = {self._stored.get(t, t) for t in self.topics}
        else:
            wanted = {self._stored.get(t, t) for t in topics}
        conns = [c for c in self._reader.connections if c.topic in wanted]
        if not conns:
            return
        it = self._reader.messages(connections=conns)
        index = 0
        while True:
            try:
                conn, t_ns, data = next(it)
            except StopIteration:
                return
            except Exception as exc:  # a damaged chunk shows up as any decoding error
                raise CorruptBagError(
                    f'{self.files[0]}: damaged data after {index} messages ({_one_line(exc)})'
                ) from None
            yield BagMessage(
                self._shown.get(conn.topic, conn.topic), conn.msgtype, t_ns, bytes(data), index
            )
            index += 1

    def verify(self, topics: Iterable[str] | None = None) -> int:
        """Read every message of ``topics`` (all when None) once; return how many there are.

        What a tool does before it acts on a bag (``replay`` before its first
        message goes out): a damaged chunk raises here, not half-way through.
        Reads the bytes only (no decoding): about a second for 100 MB.

        Raises
        ------
        CorruptBagError
            A chunk cannot be read, or the bag holds fewer messages of the
            topics than its index says.
        """
        wanted = list(self.topics) if topics is None else list(topics)
        n = sum(1 for _ in self.messages(wanted))
        indexed = sum(self.topics[t].count for t in wanted if t in self.topics)
        if n != indexed:
            raise CorruptBagError(
                f'{self.files[0]}: {n} messages readable of the {indexed} its metadata lists; '
                f'{self._repair} may recover it'
            )
        return n

    def decode(self, msg: BagMessage):
        """Deserialize one message with the bag's typestore.

        Raises
        ------
        UnknownTypeError
            The bag stores no usable definition of the type and none is installed.
        CorruptBagError
            The bytes do not decode as the type.
        """
        if msg.msgtype not in self.typestore.fielddefs:
            raise UnknownTypeError(
                f'{self.path}: no definition of {msg.msgtype} (topic '
                f'{msg.topic}) in the bag or installed here'
            )
        try:
            return decode_cdr(
                self.typestore, msg.data, msg.msgtype, installed_matches=self._installed_matches
            )
        except Exception as exc:  # wrong bytes for the type (rclpy could not read them either)
            raise CorruptBagError(
                f'{self.path}: message {msg.index} on {msg.topic} does not '
                f'decode as {msg.msgtype} ({_one_line(exc)})'
            ) from None


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().rstrip('.')
    return (text.splitlines()[0] if text else type(exc).__name__)[:200]


# -- topic selection -------------------------------------------------------------------------
def select_topics(
    bag_topics: Mapping[str, BagTopic], requested: Sequence[str] | None = None, *, bag: str = 'bag'
) -> list[str]:
    """The topics a replay publishes.

    Parameters
    ----------
    bag_topics : mapping
        The bag's topics.
    requested : sequence of str, optional
        ``--topics``; default: the vehicle-bag topics the bag holds
        (:data:`VEHICLE_TOPICS`), so that what the graph's own nodes produce
        (e.g. ``/lab/transmitted_force`` from ``mount_sim``) is not published twice.

    Raises
    ------
    MissingTopicError
        A requested topic is not in the bag, or the bag holds no vehicle topic.
    """
    if requested:
        missing = [t for t in requested if t not in bag_topics]
        if missing:
            raise MissingTopicError(f'{bag}: no {", ".join(missing)} in the bag')
        never = [t for t in requested if t in NEVER_REPLAYED]
        if never:
            raise BagError(
                f'{bag}: {", ".join(never)} cannot be replayed; replay is the time '
                f'source and publishes its own'
            )
        return list(dict.fromkeys(requested))
    chosen = [t for t in VEHICLE_TOPICS if t in bag_topics]
    if not chosen:
        raise MissingTopicError(
            f'{bag}: none of the vehicle-bag topics '
            f'{", ".join(VEHICLE_TOPICS)}; choose topics with --topics'
        )
    return chosen


def parse_remaps(items: Iterable[str]) -> dict[str, str]:
    """``['/a:=/b', ...]`` to ``{'/a': '/b'}``.

    Raises
    ------
    BagError
        An item is not ``FROM:=TO`` with absolute names.
    """
    out = {}
    for item in items:
        src, sep, dst = item.partition(':=')
        if not sep or not src.startswith('/') or not dst.startswith('/') or ' ' in item:
            raise BagError(f'--remap {item!r}: expected FROM:=TO with absolute topic names')
        out[src] = dst
    return out


# -- blocks ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class Block:
    """The messages of one block ``(start_ns, end_ns]`` of graph time, in bag order."""

    index: int
    start_ns: int
    end_ns: int
    messages: tuple[BagMessage, ...]


class BlockAssembler:
    """Groups timestamped items into blocks, tolerating bounded disorder.

    Parameters
    ----------
    block_ns : int, optional
        Fixed block length [ns] (blocks end at multiples of it). Without it,
        blocks are the windows given to :meth:`add_window`.
    lookahead_blocks : int
        How many blocks ahead of a block the input must have reached before
        the block is closed.

    Notes
    -----
    An item whose stamp lies in a block already closed goes into the next
    block and is counted in :attr:`late`.
    """

    def __init__(
        self, *, block_ns: int | None = None, lookahead_blocks: int = _LOOKAHEAD_BLOCKS
    ) -> None:
        if block_ns is not None and block_ns <= 0:
            raise BagError(f'block length {block_ns} ns must be positive')
        self.block_ns = block_ns
        self.lookahead = int(lookahead_blocks)
        self.late = 0
        self._windows: deque[tuple[int, int]] = deque()
        self._heap: list = []
        self._seq = 0
        self._last_end: int | None = None
        self._max_stamp: int | None = None
        self._index = 0

    def add_window(self, start_ns: int, end_ns: int) -> None:
        """A block window ``(start_ns, end_ns]`` (ignored when not after the last one)."""
        last = self._windows[-1][1] if self._windows else self._last_end
        if end_ns > start_ns and (last is None or end_ns > last):
            self._windows.append((int(start_ns), int(end_ns)))

    def add(self, stamp_ns: int, item) -> None:
        """An item with graph time ``stamp_ns`` [ns]."""
        heapq.heappush(self._heap, (int(stamp_ns), self._seq, item))
        self._seq += 1
        if self._max_stamp is None or stamp_ns > self._max_stamp:
            self._max_stamp = int(stamp_ns)

    def ready(self) -> list[Block]:
        """Blocks that can be closed now."""
        out = []
        if self.block_ns is None:
            while len(self._windows) > self.lookahead:
                out.append(self._emit(*self._windows.popleft()))
            return out
        b = self.block_ns
        while True:
            end = self._next_grid_end()
            if end is None or end + self.lookahead * b > self._max_stamp:
                return out
            out.append(self._emit(end - b, end))

    def finish(self) -> list[Block]:
        """Close every remaining block (end of input)."""
        out = []
        if self.block_ns is None:
            while self._windows:
                out.append(self._emit(*self._windows.popleft()))
            if self._heap:
                start = self._last_end if self._last_end is not None else self._heap[0][0] - 1
                out.append(self._emit(start, max(self._max_stamp, start + 1)))
            return out
        while self._heap:
            end = self._next_grid_end()
            out.append(self._emit(end - self.block_ns, end))
        return out

    def _next_grid_end(self) -> int | None:
        if self._last_end is not None:
            return self._last_end + self.block_ns
        if not self._heap:
            return None
        return -(-self._heap[0][0] // self.block_ns) * self.block_ns

    def _emit(self, start_ns: int, end_ns: int) -> Block:
        items = []
        while self._heap and self._heap[0][0] <= end_ns:
            stamp, seq, item = heapq.heappop(self._heap)
            if self._last_end is not None and stamp <= self._last_end:
                self.late += 1
            items.append((seq, item))
        items.sort(key=lambda x: x[0])
        self._last_end = end_ns
        block = Block(self._index, start_ns, end_ns, tuple(i for _, i in items))
        self._index += 1
        return block


def iter_blocks(
    source: BagSource,
    topics: Sequence[str],
    *,
    block_ns: int | None = None,
    start_s: float = 0.0,
    duration_s: float = 0.0,
    assembler: BlockAssembler | None = None,
) -> Iterator[Block]:
    """The blocks of the bag's ``topics``, streamed.

    Parameters
    ----------
    source : BagSource
    topics : sequence of str
        Topics whose messages go into the blocks.
    block_ns : int, optional
        Fixed block length [ns]; default: the windows of :data:`BLOCK_TOPIC`.
    start_s : float
        Skip the blocks that end within this long after the first block's start [s].
    duration_s : float
        Stop after this much graph time from the start point [s] (0: to the end).
    assembler : BlockAssembler, optional
        Pass one in to read its ``late`` count afterwards.

    Raises
    ------
    MissingTopicError
        No ``block_ns`` and the bag has no :data:`BLOCK_TOPIC`.
    """
    if block_ns is None:
        source.require([BLOCK_TOPIC], why='its windows define the blocks; or give a block length')
        source.require_type(BLOCK_TOPIC, 'acm_msgs/msg/PulseTrain')
    asm = assembler if assembler is not None else BlockAssembler(block_ns=block_ns)
    publish = set(topics)
    read = publish | ({BLOCK_TOPIC} if block_ns is None else set())
    header = {t: has_header(source.typestore, source.topics[t].msgtype) for t in read}

    def assembled() -> Iterator[Block]:
        for msg in source.messages(read):
            if block_ns is None and msg.topic == BLOCK_TOPIC:
                pt = source.decode(msg)
                asm.add_window(int(pt.window_start_ns), int(pt.window_end_ns))
            if msg.topic in publish:
                stamp = msg.log_time_ns
                if header[msg.topic]:
                    try:
                        stamp = header_stamp_ns(msg.data)
                    except ValueError:
                        raise CorruptBagError(
                            f'{source.path}: message {msg.index} on {msg.topic} is too short'
                        ) from None
                asm.add(stamp, msg)
            yield from asm.ready()
        yield from asm.finish()

    t0 = None
    for blk in assembled():
        if t0 is None:
            t0 = blk.start_ns + round(start_s * 1e9)
        if blk.end_ns <= t0:
            continue
        if duration_s > 0 and blk.start_ns >= t0 + round(duration_s * 1e9):
            return
        yield blk


# -- pacing -------------------------------------------------------------------------------
class WallPacer:
    """When to publish a block in wall-clock mode.

    Parameters
    ----------
    rate : float
        Bag seconds per wall second (2.0: twice as fast).
    """

    def __init__(self, rate: float) -> None:
        if not rate > 0:
            raise BagError(f'--rate {rate!r} must be positive')
        self.rate = float(rate)
        self._bag0: int | None = None
        self._wall0 = 0.0

    def delay_s(self, block_end_ns: int, wall_now_s: float) -> float:
        """Seconds to wait before publishing the block ending at ``block_end_ns`` [ns].

        The first block goes out at once and fixes the correspondence.
        """
        if self._bag0 is None:
            self._bag0 = block_end_ns
            self._wall0 = wall_now_s
            return 0.0
        due = self._wall0 + (block_end_ns - self._bag0) * 1e-9 / self.rate
        return max(0.0, due - wall_now_s)


def progress_line(*, t_ns: int, t0_ns: int, t_end_ns: int, blocks: int, wall_s: float) -> str:
    """One status line: bag time done, percent, blocks and speed."""
    done = max(0, t_ns - t0_ns) * 1e-9
    total = max(1e-9, (t_end_ns - t0_ns) * 1e-9)
    pct = min(100.0, 100.0 * done / total)
    speed = done / wall_s if wall_s > 0 else 0.0
    return f'replay {done:8.2f} / {total:.2f} s  {pct:5.1f} %  {blocks} blocks  {speed:5.2f}x'
