"""numpy arrays into ROS sequence fields without Python lists.

rosidl's Python messages keep ``float64[]`` and ``int64[]`` fields as
``array.array('d')`` and ``array.array('q')``. Filling one from
``ndarray.tolist()`` makes a Python object per sample first: a CoilCommand
with 4 x 600 samples takes 90 us that way and 13 us from the array's bytes
(measured here). The values are the same numbers bit for bit.
"""

from __future__ import annotations

import array

import numpy as np

__all__ = ['MAX_ARRAY', 'as_f64', 'f64', 'i64', 'oversized']

MAX_ARRAY = {
    'samples': 20000,  # a SampledSignal / CoilSense block: 1 s at 20 kHz (a block is 10 ms)
    'command': 20000,  # a CoilCommand window's samples (mount_sim's horizon is tighter)
    'edges': 20000,  # a PulseTrain block: 60 teeth at 10000 rev/min for 2 s
    'orders': 16,  # a HarmonicEstimate's orders
}
"""Largest array a node takes into its state, per kind of field (a few blocks' worth).

A larger message is dropped before its arrays are copied into the node's state,
counted, and named in the node's /diagnostics (``refused_messages``)."""


def f64(values) -> array.array:
    """``values`` (array-like) as the ``array.array('d')`` of a ``float64[]`` field."""
    return array.array('d', np.asarray(values, dtype=np.float64).tobytes())


def as_f64(values) -> np.ndarray:
    """A received ``float64[]`` field as a numpy array (no copy from ``array.array``)."""
    if isinstance(values, array.array):
        return np.frombuffer(values, dtype=np.float64)
    return np.asarray(values, dtype=np.float64)


def i64(values) -> array.array:
    """``values`` (array-like of integers) as the ``array.array('q')`` of an ``int64[]`` field."""
    return array.array('q', np.asarray(values, dtype=np.int64).tobytes())


def oversized(msg, fields: tuple[str, ...], kind: str) -> str:
    """Why ``msg`` is too large to take ('' when it is not): the first field beyond its bound."""
    limit = MAX_ARRAY[kind]
    for name in fields:
        n = len(getattr(msg, name))
        if n > limit:
            return f'{name} has {n} elements, more than the {limit} a message may carry'
    return ''
