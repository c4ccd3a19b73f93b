"""Repairing a bag: a complete bag of a killed recording, or of one with damaged bytes.

A killed recorder leaves an MCAP file of complete chunks but no summary, footer
or ``metadata.yaml`` (:mod:`acm_bag.recorder`, crash safety). :func:`repair_bag`
copies every complete record, read by :class:`~acm_bag.recorder.McapScan`, into
a new bag. A chunk whose CRC fails or that does not parse is left out whole: its
records may parse, but no checksum vouches for their content. With ``salvage``
its records are walked one by one (:class:`~acm_bag.recorder.DamagedChunk`) and
a message is kept only if it parses, belongs to a known channel, has a log time
inside the chunk's own span and decodes with its schema; what was kept is
reported per chunk (:class:`ChunkSalvage`), as unverified.
"""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.records import Channel as McapChannel
from mcap.records import Message as McapMessage
from mcap.records import Schema as McapSchema
from rosbags.rosbag2 import Reader, Writer
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

from acm_bag.errors import (
    BagError,
    BagNotFoundError,
    CorruptBagError,
    NotABagError,
    UnknownTypeError,
    UnsupportedBagError,
)
from acm_bag.recorder import (
    DamagedChunk,
    McapScan,
    bag_writer,
    mark_jazzy,
)
from acm_bag.typestore import decode_cdr, register_definition

__all__ = ['ChunkSalvage', 'RepairResult', 'repair_bag']


@dataclass(frozen=True)
class ChunkSalvage:
    """A damaged chunk that :func:`repair_bag` met, and what came of its messages."""

    offset: int  # where the chunk record starts in the .mcap [bytes]
    problem: str  # why it is damaged: 'CRC mismatch' or 'does not parse (...)'
    messages: int  # message records its walk framed (more may follow when ``stop``)
    stop: str = ''  # why the walk stopped before the chunk's end ('' if it did not)
    kept: int = 0  # messages kept (salvage only)
    span: tuple[int, int] | None = None  # log times of the first and last kept message [ns]
    dropped: dict[str, int] = field(default_factory=dict)  # why the others went: count per reason

    @property
    def known(self) -> bool:
        """Whether :attr:`messages` is all the chunk held (its walk reached the end)."""
        return not self.stop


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
    skipped_chunks: int = 0  # damaged chunks (CRC fails, or does not parse): not copied whole
    problem: str = ''  # what was wrong ('' if nothing)
    backup: Path | None = None  # the original MCAP, kept
    salvaged_messages: int = 0  # unverified messages kept from damaged chunks (salvage)
    #: Log times [ns] of the first and last kept message of each damaged chunk that kept any.
    salvaged_spans: list[tuple[int, int]] = field(default_factory=list)
    damaged_chunks: tuple[ChunkSalvage, ...] = ()  # each damaged chunk, in file order
    #: Topics whose channel definition came only from a damaged chunk (salvage; unverified).
    unverified_topics: tuple[str, ...] = ()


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


def repair_bag(
    path: os.PathLike | str, *, backup: bool = True, salvage: bool = False
) -> RepairResult:
    """Make a complete bag of one whose recorder was killed, or whose bytes are damaged.

    Every complete record of the MCAP file is copied, in file order and with
    its log time, into a new MCAP (summary, indexes, footer) written through
    rosbags under a temporary name; then the new file replaces the old one and
    ``metadata.yaml`` is written from the content. A bag that opens cleanly is
    left as it is. A chunk whose CRC fails or that does not parse is left out
    whole; its records are walked one by one to count its messages
    (:class:`DamagedChunk`, reported in :attr:`RepairResult.damaged_chunks`).

    Parameters
    ----------
    path : path-like
        The bag directory (or its ``.mcap`` file).
    backup : bool
        Keep the original file as ``<name>.mcap.orig`` (unless one exists).
    salvage : bool
        Inside a damaged chunk, keep each Message record that parses, belongs
        to a channel already known (from a Channel record before it in the file
        or in the same chunk), has a log time inside the chunk's own
        ``message_start_time .. message_end_time`` and decodes with its
        channel's schema (:func:`acm_bag.typestore.decode_cdr`). Off by
        default: no checksum vouches for these messages, and a damaged byte
        inside a float decodes fine and is wrong. What was kept is reported in
        :attr:`RepairResult.salvaged_messages` and ``salvaged_spans``.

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
    writer = bag_writer(tmp_root / mcap.stem)
    writer.set_custom_data('acm_tools.repaired', 'bag-repair')
    store = get_typestore(Stores.ROS2_JAZZY)
    scan = McapScan(mcap, walk_damaged=True)
    schemas: dict[int, McapSchema] = {}
    conns: dict[int, Any] = {}
    counts: dict[str, int] = {}
    unverified = _Salvage(writer, store, mcap, schemas, conns, counts) if salvage else None
    damaged: list[ChunkSalvage] = []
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
                if conn is None and unverified is not None:  # defined in a damaged chunk only
                    conn = unverified.connection(rec.channel_id)
                if conn is None:
                    raise CorruptBagError(
                        f'{mcap}: message on channel {rec.channel_id}, which was never defined'
                    )
                writer.write(conn, rec.log_time, rec.data)
                counts[conn.topic] += 1
            elif isinstance(rec, DamagedChunk):
                if unverified is not None:
                    damaged.append(unverified.chunk(rec))
                else:
                    damaged.append(ChunkSalvage(rec.offset, rec.problem, rec.messages, rec.stop))
        if scan.good_bytes <= 8:
            raise CorruptBagError(f'{mcap}: {scan.problem}')
        if not conns:
            raise CorruptBagError(f'{mcap}: no complete chunk to recover ({scan.problem})')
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
        salvaged_messages=sum(d.kept for d in damaged),
        salvaged_spans=[d.span for d in damaged if d.span is not None],
        damaged_chunks=tuple(damaged),
        unverified_topics=tuple(unverified.topics) if unverified is not None else (),
    )


class _Salvage:
    """The unverified side of a repair: the records of damaged chunks, kept only if they check out.

    Shares the repair's typestore, writer and its maps of the (verified) schemas,
    channels and per-topic counts; keeps the Schema and Channel records found in
    damaged chunks apart, and adds such a channel to the bag only when a message
    on it is kept.
    """

    def __init__(
        self,
        writer: Writer,
        store: Typestore,
        mcap: Path,
        schemas: dict[int, McapSchema],
        conns: dict[int, Any],
        counts: dict[str, int],
    ) -> None:
        self.writer, self.store, self.mcap = writer, store, mcap
        self.schemas, self.conns, self.counts = schemas, conns, counts
        self.own_schemas: dict[int, McapSchema] = {}  # from damaged chunks
        self.own_channels: dict[int, McapChannel] = {}  # from damaged chunks
        self.unusable: set[int] = set()  # channel ids whose definition does not serve
        self.topics: list[str] = []  # topics added from a damaged chunk's Channel record
        self.installed_matches: dict[str, bool] = {}  # decode_cdr's cache

    def msgtype(self, channel_id: int) -> str | None:
        """The type of a known channel with a usable definition (registered in the store)."""
        conn = self.conns.get(channel_id)
        if conn is not None:
            return conn.msgtype
        channel = self.own_channels.get(channel_id)
        if channel is None or channel_id in self.unusable:
            return None
        schema = self._schema(channel)
        try:
            if schema is None or not schema.data:
                raise UnknownTypeError('no stored definition')
            text = schema.data.decode('utf-8', errors='replace')
            register_definition(self.store, schema.name, text, encoding=schema.encoding)
            if schema.name not in self.store.fielddefs:
                raise UnknownTypeError(schema.name)
        except UnknownTypeError:
            self.unusable.add(channel_id)
            return None
        return schema.name

    def connection(self, channel_id: int):
        """The bag connection of a known channel (one of a damaged chunk added on first use)."""
        conn = self.conns.get(channel_id)
        if conn is not None or self.msgtype(channel_id) is None:
            return conn
        channel = self.own_channels[channel_id]
        try:
            conn = _add_channel(self.writer, self.store, channel, self._schema(channel), self.mcap)
        except BagError:  # a definition rosbags can register but not hash
            self.unusable.add(channel_id)
            return None
        self.conns[channel_id] = conn
        self.counts.setdefault(channel.topic, 0)
        self.topics.append(channel.topic)
        return conn

    def chunk(self, chunk: DamagedChunk) -> ChunkSalvage:
        """Write the messages of ``chunk`` that check out; say what came of the others."""
        dropped: dict[str, int] = {}
        times: list[int] = []
        parsed = 0
        for rec in chunk.records:
            if isinstance(rec, McapSchema):
                if rec.id not in self.schemas:
                    self.own_schemas.setdefault(rec.id, rec)
            elif isinstance(rec, McapChannel):
                if rec.id not in self.conns:
                    self.own_channels.setdefault(rec.id, rec)
            else:
                parsed += 1
                why = self._doubt(rec, chunk)
                conn = None if why else self.connection(rec.channel_id)
                if conn is None:
                    why = why or 'no usable definition'
                    dropped[why] = dropped.get(why, 0) + 1
                    continue
                self.writer.write(conn, rec.log_time, rec.data)
                self.counts[conn.topic] += 1
                times.append(rec.log_time)
        if chunk.messages > parsed:
            dropped['do not parse'] = chunk.messages - parsed
        span = (min(times), max(times)) if times else None
        return ChunkSalvage(
            chunk.offset, chunk.problem, chunk.messages, chunk.stop, len(times), span, dropped
        )

    def _doubt(self, msg: McapMessage, chunk: DamagedChunk) -> str:
        """Why ``msg`` of a damaged chunk is not kept ('' when it checks out)."""
        known = msg.channel_id in self.conns or msg.channel_id in self.own_channels
        msgtype = self.msgtype(msg.channel_id)
        if msgtype is None:
            return 'no usable definition' if known else 'unknown channel'
        if not chunk.start_ns <= msg.log_time <= chunk.end_ns:
            return "log time outside the chunk's"
        try:
            decode_cdr(self.store, msg.data, msgtype, installed_matches=self.installed_matches)
        except Exception:  # any failure to decode: the bytes are not the type's
            return 'do not decode'
        return ''

    def _schema(self, channel: McapChannel) -> McapSchema | None:
        return self.schemas.get(channel.schema_id) or self.own_schemas.get(channel.schema_id)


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
