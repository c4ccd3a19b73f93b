"""Status codes of the harmonic estimate, in one place (no ROS).

The values are ``acm_msgs/HarmonicEstimate``'s ``STATUS_*`` constants; the
estimator reports them, the controller reads them (a test checks the message
definition against this enum).
"""

from __future__ import annotations

from enum import IntEnum

__all__ = ['EstimateStatus']


class EstimateStatus(IntEnum):
    """State of the estimate; the values match ``acm_msgs/HarmonicEstimate`` STATUS_*."""

    OK = 0
    NO_SIGNAL = 1  # no pulses (or stale pulses)
    SYNCING = 2  # searching the tooth-wheel gap or the cam edge
    FAULT = 3  # tooth count or timing inconsistent; resynchronising
    OUT_OF_RANGE = 4  # speed outside the valid range
    OUTSIDE_MAP = 5  # operating point outside the gain map grid
