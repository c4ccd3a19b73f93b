"""A plain ``.mcap`` file (no rosbag2 ``metadata.yaml``) read through the ``mcap`` library.

Foxglove, ``mcap convert``, ``mcap_ros2``'s writer and recorders other than rosbag2 write a
single MCAP file with the ROS 2 profile: each channel names its topic, its schema holds the
message type and its definition (``ros2msg`` or ``ros2idl``), the messages are CDR. What
:class:`acm_bag.replay.BagSource` needs of a bag, the topics with their types, counts and
offered QoS, the time span and the messages in log-time order, is all in such a file's
summary and chunks. :class:`McapFileReader` gives it with the subset of the interface of
rosbags' rosbag2 ``Reader`` that ``BagSource`` uses, so the tools read both alike.
No rclpy here.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace

from mcap.reader import make_reader
from ruamel.yaml import YAML

from acm_bag.errors import CorruptBagError, UnsupportedBagError

__all__ = ['McapFileReader', 'offered_qos_from_metadata']

# rmw's numeric QoS enums, as older rosbag2 versions store them.
_RELIABILITY = {0: 'SYSTEM_DEFAULT', 1: 'RELIABLE', 2: 'BEST_EFFORT'}
_DURABILITY = {0: 'SYSTEM_DEFAULT', 1: 'TRANSIENT_LOCAL', 2: 'VOLATILE'}


def offered_qos_from_metadata(text: str) -> tuple:
    """The offered QoS profiles of a channel's ``offered_qos_profiles`` metadata (YAML).

    Each profile comes back with ``reliability.name`` and ``durability.name`` as rosbags
    gives them (``'RELIABLE'``, ``'TRANSIENT_LOCAL'``, ...); what cannot be read gives none.
    """
    try:
        profiles = YAML(typ='safe').load(text) if text.strip() else []
    except Exception:  # a recorder's free-form text: no profile is better than a wrong one
        return ()

    def name(v: object, table: dict) -> SimpleNamespace:
        return SimpleNamespace(
            name=table.get(v, '') if isinstance(v, int) else str(v or '').upper()
        )

    return tuple(
        SimpleNamespace(
            reliability=name(p.get('reliability'), _RELIABILITY),
            durability=name(p.get('durability'), _DURABILITY),
        )
        for p in (profiles if isinstance(profiles, list) else [])
        if isinstance(p, dict)
    )


@dataclass
class _Connection:
    """One channel, shaped as a rosbags connection (the fields BagSource reads)."""

    id: int
    topic: str
    msgtype: str
    msgcount: int
    msgdef: SimpleNamespace
    ext: SimpleNamespace = field(default_factory=SimpleNamespace)


class McapFileReader:
    """Reads a plain ROS 2 MCAP file as rosbags' ``Reader`` reads a bag folder.

    Parameters
    ----------
    path : Path
        The ``.mcap`` file.

    Raises
    ------
    CorruptBagError
        From :meth:`open`: the file has no readable summary (an unfinished recording).
    UnsupportedBagError
        From :meth:`open`: a channel is not CDR, or its schema is not a ROS 2 one.
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._file = None
        self._reader = None
        self.connections: list[_Connection] = []
        self.message_count = 0
        self.start_time = 0
        self.end_time = 0

    @property
    def is_open(self) -> bool:
        return self._file is not None

    def open(self) -> None:
        self._file = self.path.open('rb')
        self._reader = make_reader(self._file)
        summary = self._reader.get_summary()
        if summary is None or summary.statistics is None:
            self.close()
            raise CorruptBagError(
                f'{self.path}: no summary (an unfinished recording?); '
                f'bag-repair {self.path.parent} may recover it'
            )
        stats = summary.statistics
        for cid, ch in sorted(summary.channels.items()):
            schema = summary.schemas.get(ch.schema_id)
            if ch.message_encoding != 'cdr' or schema is None:
                self.close()
                raise UnsupportedBagError(
                    f'{self.path}: topic {ch.topic} is {ch.message_encoding!r}, not ROS 2 CDR'
                )
            if schema.encoding not in ('ros2msg', 'ros2idl'):
                self.close()
                raise UnsupportedBagError(
                    f'{self.path}: topic {ch.topic} has a {schema.encoding!r} schema, '
                    f'not a ROS 2 message definition'
                )
            self.connections.append(
                _Connection(
                    cid,
                    ch.topic,
                    schema.name,
                    int(stats.channel_message_counts.get(cid, 0)),
                    SimpleNamespace(
                        format=SimpleNamespace(
                            name='IDL' if schema.encoding == 'ros2idl' else 'MSG'
                        ),
                        data=schema.data.decode('utf-8'),
                    ),
                    SimpleNamespace(
                        offered_qos_profiles=offered_qos_from_metadata(
                            ch.metadata.get('offered_qos_profiles', '')
                        )
                    ),
                )
            )
        self.message_count = int(stats.message_count)
        self.start_time = int(stats.message_start_time)
        # As rosbags gives a bag's end: just after its last message.
        self.end_time = int(stats.message_end_time) + 1 if self.message_count else 0

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
        self._file = None
        self._reader = None

    def messages(
        self, connections: Iterable[_Connection] = ()
    ) -> Iterator[tuple[_Connection, int, bytes]]:
        """``(connection, log time [ns], CDR bytes)`` of ``connections`` in log-time order."""
        by_id = {c.id: c for c in connections}
        if not by_id or self._reader is None:
            return
        topics = sorted({c.topic for c in by_id.values()})
        for _, channel, message in self._reader.iter_messages(topics=topics, log_time_order=True):
            conn = by_id.get(channel.id)
            if conn is not None:
                yield conn, message.log_time, message.data
