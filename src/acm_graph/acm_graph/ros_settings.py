"""Declare a node's ROS parameters from a core's settings dataclass.

The meaning, unit and range of each parameter are written once, in the
core's dataclass (``acm_model.settings.setting``); this module turns them into
ROS parameter descriptors, reads the values back into the frozen dataclass,
and refuses out-of-range values with one line that names the parameter.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.node import Node

from acm_model.errors import ParameterError
from acm_model.settings import settings_from_mapping

__all__ = ['declare_settings', 'read_settings']


def _descriptor(name: str, default: Any, info: Any) -> ParameterDescriptor:
    """Descriptor with description, unit and range text.

    The range is stated in ``additional_constraints`` rather than as a ROS
    range and the typing is dynamic: ``settings_from_mapping`` checks values
    and types with a one-line message, where rclpy would raise at declaration.
    """
    unit = f' [{info.unit}]' if info.unit not in ('', '1') else ''
    d = ParameterDescriptor(name=name, description=f'{info.description}{unit}')
    d.additional_constraints = f'allowed: {info.range_text()}'
    d.dynamic_typing = True
    if isinstance(default, bool):
        d.type = ParameterType.PARAMETER_BOOL
    elif isinstance(default, int):
        d.type = ParameterType.PARAMETER_INTEGER
    elif isinstance(default, float):
        d.type = ParameterType.PARAMETER_DOUBLE
    elif isinstance(default, str):
        d.type = ParameterType.PARAMETER_STRING
    elif isinstance(default, tuple) and default and all(isinstance(v, str) for v in default):
        d.type = ParameterType.PARAMETER_STRING_ARRAY
    elif isinstance(default, tuple):
        d.type = ParameterType.PARAMETER_DOUBLE_ARRAY
    return d


def declare_settings(node: Node, cls: type, *, prefix: str = '') -> None:
    """Declare one ROS parameter per field of settings class ``cls``."""
    for f in dataclasses.fields(cls):
        info = f.metadata['setting']
        default = f.default
        if isinstance(default, tuple):
            # An empty list has no ROS type: declare it unset (read back as ()).
            default = list(default) if default else None
        node.declare_parameter(prefix + f.name, default, _descriptor(f.name, f.default, info))


def read_settings(node: Node, cls: type, *, prefix: str = '') -> Any:
    """Build ``cls`` from the node's current parameter values.

    Raises
    ------
    ParameterError
        One line naming the node, the parameter, the bad value and the range.
    """
    values = {}
    for f in dataclasses.fields(cls):
        value = node.get_parameter(prefix + f.name).value
        if isinstance(f.default, tuple):
            if value is not None and not isinstance(value, list | tuple):
                raise ParameterError(
                    f'{node.get_name()}: {prefix + f.name} must be a list (e.g. '
                    f'{prefix + f.name}:="[...]"), got {value!r}'
                )
            value = tuple(value) if value is not None else ()
        elif (
            isinstance(f.default, float) and isinstance(value, int) and not isinstance(value, bool)
        ):
            value = float(value)
        values[f.name] = value
    try:
        return settings_from_mapping(cls, values, node.get_name())
    except ParameterError:
        raise
    except (TypeError, ValueError) as exc:
        raise ParameterError(f'{node.get_name()}: {exc}') from None
