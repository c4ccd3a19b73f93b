"""The one error root of the bag tools: every failure the user can cause is a :class:`BagError`.

Each message is one line that names the file (or topic, or type) and says what
is wrong with it, so a command-line tool can print it as is and exit with code 2.
"""

from __future__ import annotations

__all__ = [
    'BagError',
    'BagNotFoundError',
    'CorruptBagError',
    'MissingTopicError',
    'NotABagError',
    'OutputExistsError',
    'UnknownTypeError',
    'UnsupportedBagError',
]


class BagError(Exception):
    """Root of the errors of :mod:`acm_bag`; the message is one line."""


class BagNotFoundError(BagError):
    """The given path does not exist."""


class NotABagError(BagError):
    """The path exists but is not a rosbag2 directory (no metadata.yaml, no .mcap)."""


class UnsupportedBagError(BagError):
    """A rosbag2 bag this project does not read (sqlite3 storage, compression, version)."""


class CorruptBagError(BagError):
    """A truncated or damaged MCAP file, or metadata that does not match it."""


class MissingTopicError(BagError):
    """The bag lacks a topic the tool needs (or the user asked for)."""


class UnknownTypeError(BagError):
    """A message type whose definition or Python class is not available here."""


class OutputExistsError(BagError):
    """The output path exists already and is not overwritten."""
