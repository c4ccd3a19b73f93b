"""Typed, validated settings dataclasses shared by the cores and their ROS nodes (no ROS here).

A core declares its settings as a frozen dataclass whose fields are made with
:func:`setting`: each carries a unit, a description and its allowed range.
:func:`settings_from_mapping` builds and validates one from plain values (a
YAML mapping, or ROS parameters read by a node), raising one
:class:`~acm_model.errors.ParameterError` line that names the setting, the
bad value and the allowed range. A node declares one ROS parameter per field
from the same metadata, so a parameter's meaning is written once.

Examples
--------
>>> from dataclasses import dataclass
>>> @dataclass(frozen=True)
... class Demo:
...     rpm: float = setting(750.0, unit='rev/min', description='idle speed', low=300.0)
>>> settings_from_mapping(Demo, {'rpm': 800}).rpm
800.0
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from acm_model.errors import ParameterError

__all__ = ['SettingInfo', 'setting', 'setting_info', 'settings_from_mapping', 'settings_to_dict']


@dataclass(frozen=True)
class SettingInfo:
    """Metadata of one setting: what it means and which values it allows."""

    unit: str
    description: str
    low: float | None = None
    high: float | None = None
    low_exclusive: bool = False
    choices: tuple[Any, ...] | None = None

    def range_text(self) -> str:
        """Human-readable allowed range, e.g. ``'> 0'`` or ``'one of idle_d, steady'``."""
        if self.choices is not None:
            return 'one of ' + ', '.join(str(c) for c in self.choices)
        lo = '' if self.low is None else f'{">" if self.low_exclusive else ">="} {self.low:g}'
        hi = '' if self.high is None else f'<= {self.high:g}'
        return ' and '.join(p for p in (lo, hi) if p) or 'any value'


def setting(
    default: Any,
    *,
    unit: str,
    description: str,
    low: float | None = None,
    high: float | None = None,
    low_exclusive: bool = False,
    choices: Sequence[Any] | None = None,
) -> Any:
    """A dataclass field with :class:`SettingInfo` metadata.

    Parameters
    ----------
    default : bool, int, float, str or tuple
        Default value; its type is the setting's type (a tuple default means
        a list-valued setting).
    unit : str
        SI unit, or ``'1'`` for dimensionless, ``''`` for names and flags.
    description : str
        One line that says what the setting does.
    low, high : float, optional
        Inclusive bounds for numbers (``low_exclusive`` makes ``low`` strict).
    choices : sequence, optional
        The allowed values of a string setting.
    """
    info = SettingInfo(
        unit,
        description,
        low,
        high,
        low_exclusive,
        tuple(choices) if choices is not None else None,
    )
    if isinstance(default, list):
        default = tuple(default)
    return dataclasses.field(default=default, metadata={'setting': info})


def setting_info(cls: type, name: str) -> SettingInfo:
    """The :class:`SettingInfo` of field ``name`` of settings class ``cls``."""
    for f in dataclasses.fields(cls):
        if f.name == name:
            return f.metadata['setting']
    raise ParameterError(f'unknown setting {name!r}')


def _convert(name: str, default: Any, raw: Any, info: SettingInfo, origin: str) -> Any:
    where = f'{origin}: ' if origin else ''
    if isinstance(default, bool):
        if not isinstance(raw, bool):
            raise ParameterError(f'{where}{name} must be true or false, got {raw!r}')
        return raw
    if isinstance(default, int | float):
        if isinstance(raw, bool) or not isinstance(raw, int | float):
            raise ParameterError(f'{where}{name} must be a number [{info.unit}], got {raw!r}')
        value = int(raw) if isinstance(default, int) and float(raw).is_integer() else raw
        if isinstance(default, int) and not isinstance(value, int):
            raise ParameterError(f'{where}{name} must be an integer, got {raw!r}')
        value = float(value) if isinstance(default, float) else value
        if not math.isfinite(value):
            raise ParameterError(f'{where}{name} must be finite, got {raw!r}')
        bad_low = info.low is not None and (
            value <= info.low if info.low_exclusive else value < info.low
        )
        bad_high = info.high is not None and value > info.high
        if bad_low or bad_high:
            raise ParameterError(
                f'{where}{name} = {raw!r} is out of range: allowed {info.range_text()}'
                f'{" " + info.unit if info.unit not in ("", "1") else ""}'
            )
        return value
    if isinstance(default, str):
        if not isinstance(raw, str):
            raise ParameterError(f'{where}{name} must be a string, got {raw!r}')
        if info.choices is not None and raw not in info.choices:
            raise ParameterError(f'{where}{name} = {raw!r} is not allowed: {info.range_text()}')
        return raw
    if isinstance(default, tuple):
        if isinstance(raw, str) or not isinstance(raw, Sequence):
            raise ParameterError(f'{where}{name} must be a list, got {raw!r}')
        return tuple(raw)
    raise ParameterError(f'{where}{name}: unsupported setting type {type(default).__name__}')


def settings_from_mapping(cls: type, mapping: Mapping[str, Any], origin: str = '') -> Any:
    """Build settings ``cls`` from a mapping; missing keys keep their defaults.

    Parameters
    ----------
    cls : type
        A frozen dataclass whose fields were made with :func:`setting`.
    mapping : Mapping
        Values by field name.
    origin : str, optional
        File or node name to start error messages with.

    Raises
    ------
    ParameterError
        One line naming the setting, the bad value and the allowed range, for
        an unknown key, a wrong type or a value out of range. A ``validate``
        method of ``cls``, when present, is called last for cross-field rules.
    """
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(mapping) - set(fields))
    if unknown:
        where = f'{origin}: ' if origin else ''
        raise ParameterError(f'{where}unknown setting {unknown[0]!r}')
    values = {}
    for name, f in fields.items():
        if name in mapping:
            values[name] = _convert(name, f.default, mapping[name], f.metadata['setting'], origin)
    obj = cls(**values)
    check = getattr(obj, 'validate', None)
    if callable(check):
        check()
    return obj


def settings_to_dict(obj: Any) -> dict[str, Any]:
    """Field values of a settings object by name (tuples stay tuples)."""
    return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}
