"""Shared physics of the sensorless active engine mount (no ROS in here).

Modules
-------
params
    Tables 2 and 3 as frozen dataclasses loaded from YAML data files.
mount
    The hydraulic mount with base motion, Eqs. 1-11: frequency response and
    state-space form (continuous and exact discretisation).
actuator
    The two-coil Maxwell actuator, Eq. 13, runner equations 14-15 and the
    coil electrics with the gap-dependent inductance of Eq. 26.
cli
    ``acm-model`` command line (``acm-model bode`` writes the Fig. 8 curves).
"""

from acm_model.errors import ModelError, ParameterError
from acm_model.params import (
    ActuatorParams,
    MountParams,
    load_actuator_params,
    load_mount_params,
)

__all__ = [
    'ActuatorParams',
    'ModelError',
    'MountParams',
    'ParameterError',
    'load_actuator_params',
    'load_mount_params',
]
