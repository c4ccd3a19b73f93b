"""Error root of :mod:`acm_estimator`: one class a caller catches, one line a user reads."""

from __future__ import annotations

from acm_model.errors import ParameterError

__all__ = [
    'EstimatorError',
    'EstimatorSettingsError',
    'GainMapError',
    'LearningError',
    'ToothTableError',
]


class EstimatorError(Exception):
    """Root of every error raised by :mod:`acm_estimator`."""


class EstimatorSettingsError(EstimatorError, ParameterError):
    """Estimator settings that are each in range but do not fit together.

    Also a :class:`acm_model.errors.ParameterError`, so a node that validates
    parameters with :func:`acm_model.settings.settings_from_mapping` catches
    both with one ``except``.
    """


class GainMapError(EstimatorError, ValueError):
    """A gain map file is missing, malformed, non-monotonic or inconsistent.

    The message is one line that names the file and the problem.
    """


class ToothTableError(EstimatorError, ValueError):
    """A tooth-pitch error table file is missing, malformed or for another wheel."""


class LearningError(EstimatorError):
    """The tooth-error learner has not seen enough data to give a table."""
