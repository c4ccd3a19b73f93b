"""Declare a node's ROS parameters from a core's settings dataclass.

The meaning, unit and range of each parameter are written once, in the
core's dataclass (``acm_model.settings.setting``); this module turns them into
ROS parameter descriptors, reads the values back into the frozen dataclass,
and refuses out-of-range values with one line that names the parameter.

A parameter is read-only unless its node applies changes at runtime (only the
controllers' core settings do): ``ros2 param set`` on it is refused with the
reason, where an accepted value would be silently ignored. A parameter given
at start-up that the node does not declare (a misspelled name) is refused by
:func:`check_overrides` with the nearest known name.
"""

from __future__ import annotations

import dataclasses
import difflib
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.node import Node

from acm_model.errors import ParameterError
from acm_model.settings import settings_from_mapping

__all__ = ['READ_ONLY_NOTE', 'check_overrides', 'declare_settings', 'read_settings']

#: The end of a read-only parameter's description (``ros2 param describe``).
READ_ONLY_NOTE = 'read at start-up: restart the node with -p NAME:=VALUE to change it'


def _descriptor(name: str, default: Any, info: Any, read_only: bool) -> ParameterDescriptor:
    """Descriptor with description, unit and range text (and whether it is read-only).

    The range is stated in ``additional_constraints`` rather than as a ROS
    range and the typing is dynamic: ``settings_from_mapping`` checks values
    and types with a one-line message, where rclpy would raise at declaration.
    """
    unit = f' [{info.unit}]' if info.unit not in ('', '1') else ''
    note = f' ({READ_ONLY_NOTE})' if read_only else ''
    d = ParameterDescriptor(
        name=name, description=f'{info.description}{unit}{note}', read_only=read_only
    )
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


def declare_settings(node: Node, cls: type, *, prefix: str = '', read_only: bool = True) -> None:
    """Declare one ROS parameter per field of settings class ``cls``.

    ``read_only=False`` only where the node applies a change at runtime (its
    parameter callback rebuilds the settings and hands them to the core).
    """
    for f in dataclasses.fields(cls):
        info = f.metadata['setting']
        default = f.default
        if isinstance(default, tuple):
            # An empty list has no ROS type: declare it unset (read back as ()).
            default = list(default) if default else None
        node.declare_parameter(
            prefix + f.name, default, _descriptor(f.name, f.default, info, read_only)
        )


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


def check_overrides(node: Node) -> None:
    """Refuse parameters given at start-up that ``node`` does not declare.

    Call after the node has declared all its parameters. ROS itself ignores
    such a value without a word, so a misspelled name would run with the
    default. ``qos_overrides.*`` (declared by rclpy only for publishers that
    allow them) are left to rclpy.

    Raises
    ------
    ParameterError
        One line naming the unknown parameter and the nearest declared name.
    """
    declared = set(node._parameters)
    unknown = sorted(
        name
        for name in node._parameter_overrides
        if name not in declared and not name.startswith('qos_overrides.')
    )
    if not unknown:
        return
    name = unknown[0]
    near = difflib.get_close_matches(name, sorted(declared), n=1, cutoff=0.6)
    hint = f"; did you mean '{near[0]}'?" if near else ''
    more = (
        f' (and {len(unknown) - 1} more unknown: {", ".join(unknown[1:])})' if unknown[1:] else ''
    )
    raise ParameterError(
        f"{node.get_name()}: unknown parameter '{name}'{hint}{more} "
        f'(ros2 param list {node.get_fully_qualified_name()} names them all)'
    )
