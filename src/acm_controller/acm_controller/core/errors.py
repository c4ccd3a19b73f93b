"""Error root of :mod:`acm_controller`: one class a caller catches, one line a user reads."""

from __future__ import annotations

__all__ = ['ControllerError', 'InputError']


class ControllerError(Exception):
    """Root of every error raised by :mod:`acm_controller`."""


class InputError(ControllerError, ValueError):
    """A request or an input value is malformed (NaN, wrong shape, out of range).

    The message names the input and quotes the bad value.
    """
