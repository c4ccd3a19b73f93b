"""Error root of :mod:`acm_model`: one class a caller catches, one line a user reads."""

from __future__ import annotations

__all__ = ['ModelError', 'ParameterError']


class ModelError(Exception):
    """Root of every error raised by :mod:`acm_model`."""


class ParameterError(ModelError, ValueError):
    """A parameter file or value is missing, malformed or physically impossible.

    The message names the file (when there is one), the key and the bad value.
    """
