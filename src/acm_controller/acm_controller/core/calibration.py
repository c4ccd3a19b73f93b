"""The end-of-line calibration record and the correction the controller takes from it (pure).

A production line measures each mount once on a rig with a force sensor
(``acm_tools.eol``, ``acm-eol``). Two complex ratios per frequency, each 1 on a
mount that is the model:

* the **actuator path** ``r_c(f) = F_y / (T_yc,model(f) C)``: what the load cell
  measured for the actuator force ``C`` the controller planned, over what the model
  predicts. It holds the coils' force per planned flux (pole area, iron gap, leakage,
  saturation, the drive itself) and the unit's ``T_yc`` against the model's (rubber,
  fluid), together;
* the **passive path** ``r_x(f) = F_y / (K_yx,model(f) X)`` with the shaker: the unit's
  passive stiffness over the model's. The controller's chassis-force estimate ``F``
  comes from a gain map made on the model's mount (``F = K_yx,model X``), so the force
  really to cancel is ``r_x F``.

With both, the force that cancels is ``C = -r_x F / (r_c T_yc,model)``: the controller's
``C = -F / T_yc,model`` (:func:`acm_controller.core.force.anti_vibration_phasors`) times

    c(f) = r_x(f) / r_c(f)                                    (EolCorrection.at)

**Reference unit.** The controller and its gain map were tuned on the reference
(golden) unit, whose own ratios are not exactly 1: the drive delivers about 1.5 % less
than it plans on the datasheet unit, and the estimator's chassis force is about as much
high, which that shortfall happens to cancel. A line keeps a golden unit and measures it
on the same rig; the record holds both, and each path's ratio is the unit's over the
golden unit's (``reference_*``; absent: 1). On a unit that is the golden one the
correction is then exactly 1, and the tuning on it is kept.

**Temperature.** The rig measures at ``rig_temperature_c``; in the car the rubber and the
fluid are at another temperature. Given one (an ECU's coolant or ambient value: a
*temperature input* that names its source), the ratios measured against the model at
the rig temperature are carried to the car's through the nominal curves of
:mod:`acm_model.temperature` (``M_T`` the model mount at ``T``, ``M_0`` the controller's
nominal one)::

    c(f, T) = r_x / r_c  *  K_yx(M_T) / K_yx(M_0)  *  T_yc(M_0) / T_yc(M_T)

Without a temperature input the car is taken at the rig temperature. A controller with a
temperature input and no record uses the same carry with ``r_x = r_c = 1``
(:func:`temperature_only`).

**Fit.** Each path: ``ln r = a(u) + j p(u)``, ``u = ln(f / f_ref)``, ``a`` and ``p`` least-
squares polynomials of low degree (3 at most) in ``u`` over the measured steps (phase
unwrapped); outside the measured range the edge's value holds. Smooth, no poles, and
the ratio's magnitude stays where the points put it.

**Record** (YAML, written by :func:`save_record`, read by :func:`load_record`)::

    # comments: what, how made
    eol_calibration:
      format: acm-eol/1
      unit: seed 0                   # which unit (a serial number on a real line)
      rig: ...                       # which rig
      rig_temperature_c: 23.0        # [degC]
      date_utc: ...
      commit: ...                    # the software that measured
      drive: flux                    # the controller drive that excited the coils
      excitation: ...                # the actuator force and the shaker's amplitude
      measured:
        frequency_hz: [...]          # the steps [Hz]
        actuator_ratio_real: [...]   # r_c, F_y / (T_yc,model C) [1]
        actuator_ratio_imag: [...]
        passive_ratio_real: [...]    # r_x, F_y / (K_yx,model X) [1] (optional)
        passive_ratio_imag: [...]
        reference_actuator_ratio_real: [...]  # the golden unit's r_c on this rig (optional)
        reference_actuator_ratio_imag: [...]
        reference_passive_ratio_real: [...]   # and its r_x (optional)
        reference_passive_ratio_imag: [...]
      fit:
        reference_frequency_hz: ...  # f_ref [Hz]
        frequency_range_hz: [lo, hi] # [Hz]
        actuator_log_magnitude: [...] # coefficients of a(u), constant first [1]
        actuator_phase_rad: [...]     # coefficients of p(u), constant first [rad]
        passive_log_magnitude: [...]
        passive_phase_rad: [...]

:func:`load_record` refuses a record that is incomplete, not finite, outside
``MAX_CORRECTION`` or whose fit does not match its own measured points, with one line.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from acm_controller.core.errors import InputError
from acm_model.mount import frequency_response
from acm_model.params import MountParams
from acm_model.temperature import mount_at_temperature

__all__ = [
    'FORMAT',
    'MAX_CORRECTION',
    'CalibrationError',
    'EolCorrection',
    'PathFit',
    'correction_from_mapping',
    'fit_path',
    'load_record',
    'record_from_rig',
    'record_text',
    'save_record',
    'temperature_only',
]

FORMAT = 'acm-eol/1'
"""The record's format tag."""

MAX_CORRECTION = 4.0
"""A path ratio beyond ``1/4 .. 4`` is a broken rig or a wrong unit, not a tolerance [1]."""

FIT_TOLERANCE = 0.15
"""The fit must meet each measured point within this share of its magnitude [1]."""

MAX_DEGREE = 3
"""Highest polynomial degree of a path's fit."""


class CalibrationError(InputError):
    """A calibration record or a rig measurement is unusable (one line says why)."""


@dataclass(frozen=True)
class PathFit:
    """One path's smooth ratio ``r(f) = exp(a(u) + j p(u))``, ``u = ln(f / f_ref)``.

    ``log_magnitude`` and ``phase_rad`` are polynomial coefficients, constant first;
    ``f`` is clamped to ``frequency_range_hz``. The default is the unity ratio.
    """

    reference_frequency_hz: float = 1.0
    frequency_range_hz: tuple[float, float] = (1e-3, 1e6)
    log_magnitude: tuple[float, ...] = (0.0,)
    phase_rad: tuple[float, ...] = (0.0,)

    def at(self, frequency_hz: float) -> complex:
        """The ratio at ``frequency_hz`` [1]."""
        lo, hi = self.frequency_range_hz
        f = min(max(float(frequency_hz), lo), hi)
        u = math.log(f / self.reference_frequency_hz)
        a = float(np.polynomial.polynomial.polyval(u, self.log_magnitude))
        p = float(np.polynomial.polynomial.polyval(u, self.phase_rad))
        return complex(math.exp(a) * complex(math.cos(p), math.sin(p)))


def fit_path(
    frequencies_hz: Sequence[float], ratio: Sequence[complex], *, degree: int = MAX_DEGREE
) -> PathFit:
    """Least-squares fit of a path's measured ratios (see the module notes).

    Raises
    ------
    CalibrationError
        Fewer than one point, frequencies not positive and increasing, a ratio not
        finite or outside ``1/MAX_CORRECTION .. MAX_CORRECTION``.
    """
    f = np.asarray(frequencies_hz, dtype=float).ravel()
    r = np.asarray(ratio, dtype=complex).ravel()
    _check_points(f, r, 'path')
    u_ref = float(np.mean(np.log(f)))
    f_ref = math.exp(u_ref)
    u = np.log(f) - u_ref
    deg = int(min(max(degree, 0), f.size - 1, MAX_DEGREE))
    a = np.polynomial.polynomial.polyfit(u, np.log(np.abs(r)), deg) if f.size > 1 else [0.0]
    ph = np.unwrap(np.angle(r))
    p = np.polynomial.polynomial.polyfit(u, ph, deg) if f.size > 1 else [0.0]
    if f.size == 1:
        a = [float(np.log(abs(r[0])))]
        p = [float(ph[0])]
    return PathFit(
        reference_frequency_hz=f_ref,
        frequency_range_hz=(float(f[0]), float(f[-1])),
        log_magnitude=tuple(float(x) for x in a),
        phase_rad=tuple(float(x) for x in p),
    )


def _check_points(f: np.ndarray, r: np.ndarray, what: str) -> None:
    if f.size == 0 or f.shape != r.shape:
        raise CalibrationError(
            f'{what}: one ratio per frequency needed, got {f.size} frequencies and {r.size} ratios'
        )
    if not (np.all(np.isfinite(f)) and np.all(f > 0.0) and np.all(np.diff(f) > 0.0)):
        raise CalibrationError(
            f'{what}: frequencies must be finite, > 0 Hz and increasing, got {f.tolist()!r}'
        )
    if not np.all(np.isfinite(r)):
        raise CalibrationError(f'{what}: a ratio is not finite')
    mag = np.abs(r)
    bad = (mag < 1.0 / MAX_CORRECTION) | (mag > MAX_CORRECTION)
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        raise CalibrationError(
            f'{what}: ratio {mag[i]:.3g} at {f[i]:g} Hz is outside '
            f'{1 / MAX_CORRECTION:g} .. {MAX_CORRECTION:g} (a broken rig or the wrong unit)'
        )


@dataclass(frozen=True)
class EolCorrection:
    """The correction of one mount from its EOL record: ``at(frequency_hz) -> complex``.

    Attributes
    ----------
    frequencies_hz : tuple of float
        The rig's steps [Hz].
    actuator_ratio, passive_ratio : tuple of complex
        The measured ``r_c`` and ``r_x`` (``passive_ratio`` empty: not measured, 1).
    reference_actuator_ratio, reference_passive_ratio : tuple of complex
        The golden unit's on the same rig (empty: 1).
    actuator, passive : PathFit
        The fits of the unit's ratios over the golden unit's.
    rig_temperature_c : float
        Where the rig measured [degC].
    meta : dict
        Unit, rig, date, commit, drive (strings).
    temperature_c : float or None
        The car's mount temperature input [degC] (None: none, the rig's is assumed).
    temperature_source : str
        Where ``temperature_c`` comes from (e.g. ``'ECU coolant'``).
    mount : MountParams or None
        The controller's nominal model mount (needed for the temperature carry).
    """

    frequencies_hz: tuple[float, ...] = ()
    actuator_ratio: tuple[complex, ...] = ()
    passive_ratio: tuple[complex, ...] = ()
    reference_actuator_ratio: tuple[complex, ...] = ()
    reference_passive_ratio: tuple[complex, ...] = ()
    actuator: PathFit = field(default_factory=PathFit)
    passive: PathFit = field(default_factory=PathFit)
    rig_temperature_c: float = 23.0
    meta: Mapping[str, str] = field(default_factory=dict)
    temperature_c: float | None = None
    temperature_source: str = ''
    mount: MountParams | None = None

    def at(self, frequency_hz: float) -> complex:
        """The factor on the controller's actuator force at ``frequency_hz`` [1]."""
        c = self.passive.at(frequency_hz) / self.actuator.at(frequency_hz)
        t = self.temperature_c if self.temperature_c is not None else self.rig_temperature_c
        if self.mount is not None and t != self.mount_reference_c:
            c *= _temperature_carry(self.mount, float(t), float(frequency_hz))
        return complex(c)

    @property
    def mount_reference_c(self) -> float:
        """The temperature of the controller's nominal mount (Table 2's) [degC]."""
        from acm_model.temperature import REFERENCE_TEMPERATURE_C

        return REFERENCE_TEMPERATURE_C

    def with_model(self, mount: MountParams) -> EolCorrection:
        """The same correction for a controller whose nominal model mount is ``mount``."""
        return replace(self, mount=mount)

    def at_temperature(self, temperature_c: float | None, *, source: str) -> EolCorrection:
        """The same correction with the car's temperature input (None: none).

        ``source`` says where the value comes from (an ECU's coolant or ambient
        temperature, a mount sensor); it is required with a value.
        """
        if temperature_c is None:
            return replace(self, temperature_c=None, temperature_source='')
        t = float(temperature_c)
        if not (math.isfinite(t) and -40.0 <= t <= 125.0):
            raise CalibrationError(
                f'mount temperature {temperature_c!r} degC: expected -40 to 125'
            )
        if not str(source).strip():
            raise CalibrationError('a temperature input must say where it comes from (source)')
        return replace(self, temperature_c=t, temperature_source=str(source))

    def describe(self) -> str:
        """One line: the unit, the rig and the temperature input."""
        unit = self.meta.get('unit', '?') if self.frequencies_hz else 'no EOL record'
        temp = (
            f'mount at {self.temperature_c:g} degC ({self.temperature_source})'
            if self.temperature_c is not None
            else 'no temperature input'
        )
        rig = f'rig at {self.rig_temperature_c:g} degC' if self.frequencies_hz else 'model only'
        return f'{unit}, {rig}, {temp}'


def _temperature_carry(mount: MountParams, temperature_c: float, f_hz: float) -> complex:
    """``K_yx(M_T) / K_yx(M_0) * T_yc(M_0) / T_yc(M_T)`` at ``f_hz`` (module notes)."""
    r0 = frequency_response(mount, f_hz)
    rt = frequency_response(mount_at_temperature(mount, temperature_c), f_hz)
    return complex(rt.kyx[0] / r0.kyx[0] * r0.tyc[0] / rt.tyc[0])


def temperature_only(mount: MountParams, temperature_c: float, *, source: str) -> EolCorrection:
    """No EOL record, a temperature input: the model carried to ``temperature_c``."""
    return EolCorrection(mount=mount).at_temperature(temperature_c, source=source)


def record_from_rig(
    *,
    frequencies_hz: Sequence[float],
    actuator_ratio: Sequence[complex],
    passive_ratio: Sequence[complex] | None,
    rig_temperature_c: float,
    meta: Mapping[str, str],
    reference_actuator_ratio: Sequence[complex] | None = None,
    reference_passive_ratio: Sequence[complex] | None = None,
) -> EolCorrection:
    """The correction (with its fits) from a rig's measured ratios.

    ``reference_*``: the golden unit's ratios on the same rig and steps (module notes).
    """
    f = tuple(float(x) for x in frequencies_hz)
    rc = tuple(complex(x) for x in actuator_ratio)
    rx = tuple(complex(x) for x in passive_ratio) if passive_ratio is not None else ()
    gc = tuple(complex(x) for x in reference_actuator_ratio or ())
    gx = tuple(complex(x) for x in reference_passive_ratio or ()) if rx else ()
    for name, ref, own in (('actuator', gc, rc), ('passive', gx, rx)):
        if ref and len(ref) != len(own):
            raise CalibrationError(f'reference {name} ratio: one per frequency ({len(f)})')
    t = float(rig_temperature_c)
    if not (math.isfinite(t) and -40.0 <= t <= 125.0):
        raise CalibrationError(f'rig temperature {rig_temperature_c!r} degC: expected -40 to 125')
    corr = EolCorrection(
        frequencies_hz=f,
        actuator_ratio=rc,
        passive_ratio=rx,
        reference_actuator_ratio=gc,
        reference_passive_ratio=gx,
        actuator=fit_path(f, _over(rc, gc)),
        passive=fit_path(f, _over(rx, gx)) if rx else PathFit(),
        rig_temperature_c=t,
        meta={str(k): str(v) for k, v in meta.items()},
    )
    _check_fit(corr, 'rig')
    return corr


def _over(own: tuple[complex, ...], ref: tuple[complex, ...]) -> tuple[complex, ...]:
    """The unit's ratios over the golden unit's (``ref`` empty: as they are)."""
    return tuple(a / b for a, b in zip(own, ref, strict=True)) if ref else own


def _check_fit(c: EolCorrection, where: str) -> None:
    for name, fit, pts in (
        ('actuator', c.actuator, _over(c.actuator_ratio, c.reference_actuator_ratio)),
        ('passive', c.passive, _over(c.passive_ratio, c.reference_passive_ratio)),
    ):
        for f, r in zip(c.frequencies_hz, pts, strict=False):
            err = abs(fit.at(f) - r) / abs(r)
            if err > FIT_TOLERANCE:
                raise CalibrationError(
                    f'{where}: the {name} fit misses its point at {f:g} Hz by {100 * err:.0f} % '
                    f'(more than {100 * FIT_TOLERANCE:g} %): the measurement is not smooth'
                )


_HEADER = """\
# ACM end-of-line calibration record (acm_controller.core.calibration; written by acm-eol,
# acm_tools.eol). One mount measured once on a rig with a force sensor: the engine side on
# a shaker or held still, the chassis side on the load cell (F_y).
#   actuator path r_c = F_y / (T_yc,model C): C the actuator force the controller planned
#     (its own command path drove the coils), T_yc the model's at the rig temperature;
#   passive path  r_x = F_y / (K_yx,model X): X the shaker's engine-side displacement.
#   reference_*: the same of the rig's golden (reference) unit; the fits are of the unit's
#     ratios over the golden unit's (1 on the golden unit: the controller's tuning kept).
# The controller multiplies its actuator force C = -F / T_yc by c(f) = r_x / r_c (carried
# to the car's mount temperature through acm_model.temperature when it has that input).
# fit: ln r = a(u) + j p(u), u = ln(f / reference_frequency_hz), polynomial coefficients
# constant first; outside frequency_range_hz the edge's value holds.
"""


def record_text(c: EolCorrection) -> str:
    """The record as commented YAML (the module notes give the layout)."""
    if not c.frequencies_hz:
        raise CalibrationError('a correction without rig points has no record')

    def parts(z: Sequence[complex]) -> tuple[list[float], list[float]]:
        return [round(x.real, 6) for x in z], [round(x.imag, 6) for x in z]

    ar, ai = parts(c.actuator_ratio)
    body: dict[str, Any] = {
        'format': FORMAT,
        **{k: str(v) for k, v in c.meta.items()},
        'rig_temperature_c': c.rig_temperature_c,
        'measured': {'frequency_hz': list(c.frequencies_hz)},
    }
    m = body['measured']
    m['actuator_ratio_real'], m['actuator_ratio_imag'] = ar, ai
    if c.passive_ratio:
        m['passive_ratio_real'], m['passive_ratio_imag'] = parts(c.passive_ratio)
    if c.reference_actuator_ratio:
        re, im = parts(c.reference_actuator_ratio)
        m['reference_actuator_ratio_real'], m['reference_actuator_ratio_imag'] = re, im
    if c.reference_passive_ratio:
        re, im = parts(c.reference_passive_ratio)
        m['reference_passive_ratio_real'], m['reference_passive_ratio_imag'] = re, im
    fit: dict[str, Any] = {
        'reference_frequency_hz': round(c.actuator.reference_frequency_hz, 6),
        'frequency_range_hz': list(c.actuator.frequency_range_hz),
        'actuator_log_magnitude': list(c.actuator.log_magnitude),
        'actuator_phase_rad': list(c.actuator.phase_rad),
    }
    if c.passive_ratio:
        fit['passive_log_magnitude'] = list(c.passive.log_magnitude)
        fit['passive_phase_rad'] = list(c.passive.phase_rad)
    body['fit'] = fit
    return _HEADER + yaml.safe_dump(
        {'eol_calibration': body}, sort_keys=False, default_flow_style=None, width=100
    )


def save_record(c: EolCorrection, path: str | Path) -> None:
    """Write the record of ``c`` to ``path`` (commented YAML)."""
    text = record_text(c)
    try:
        Path(path).write_text(text, encoding='utf-8')
    except OSError as exc:
        raise CalibrationError(f'{path}: cannot write the record ({exc.strerror})') from None


def _floats(d: Mapping[str, Any], key: str, where: str) -> list[float]:
    v = d.get(key)
    if not isinstance(v, list) or not v:
        raise CalibrationError(f'{where}: {key} must be a non-empty list of numbers')
    try:
        out = [float(x) for x in v]
    except (TypeError, ValueError):
        raise CalibrationError(f'{where}: {key} must be a list of numbers, got {v!r}') from None
    if not all(math.isfinite(x) for x in out):
        raise CalibrationError(f'{where}: {key} has a value that is not finite')
    return out


def load_record(path: str | Path) -> EolCorrection:
    """Read and check an EOL record (see the module notes).

    Raises
    ------
    CalibrationError
        One line naming the file and what is wrong with it.
    """
    where = str(path)
    try:
        text = Path(path).read_text(encoding='utf-8')
    except FileNotFoundError:
        raise CalibrationError(f'{where}: file not found') from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CalibrationError(f'{where}: cannot read a text file ({exc})') from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        line = f' at line {mark.line + 1}' if mark is not None else ''
        raise CalibrationError(f'{where}: not valid YAML{line}') from None
    return correction_from_mapping(doc, where)


def correction_from_mapping(doc: Any, where: str = 'record') -> EolCorrection:
    """The correction of a parsed record (``{'eol_calibration': {...}}``)."""
    if not isinstance(doc, Mapping) or not isinstance(doc.get('eol_calibration'), Mapping):
        raise CalibrationError(f'{where}: no eol_calibration mapping (not an EOL record)')
    d = doc['eol_calibration']
    if d.get('format') != FORMAT:
        raise CalibrationError(f'{where}: format {d.get("format")!r}, expected {FORMAT!r}')
    for key in ('measured', 'fit'):
        if not isinstance(d.get(key), Mapping):
            raise CalibrationError(f'{where}: {key} must be a mapping')
    m, fit = d['measured'], d['fit']
    try:
        rig_c = float(d.get('rig_temperature_c'))
    except (TypeError, ValueError):
        raise CalibrationError(f'{where}: rig_temperature_c must be a number [degC]') from None
    f = _floats(m, 'frequency_hz', where)

    def ratio(name: str) -> tuple[complex, ...]:
        re = _floats(m, f'{name}_ratio_real', where)
        im = _floats(m, f'{name}_ratio_imag', where)
        if len(re) != len(f) or len(im) != len(f):
            raise CalibrationError(
                f'{where}: {name}_ratio_real/imag need one value per frequency ({len(f)})'
            )
        z = tuple(complex(a, b) for a, b in zip(re, im, strict=True))
        _check_points(np.array(f), np.array(z), f'{where}: {name} ratio')
        return z

    rc = ratio('actuator')
    rx = ratio('passive') if 'passive_ratio_real' in m else ()
    gc = ratio('reference_actuator') if 'reference_actuator_ratio_real' in m else ()
    gx = ratio('reference_passive') if rx and 'reference_passive_ratio_real' in m else ()
    try:
        f_ref = float(fit.get('reference_frequency_hz'))
    except (TypeError, ValueError):
        raise CalibrationError(f'{where}: fit.reference_frequency_hz must be a number') from None
    rng = _floats(fit, 'frequency_range_hz', where)
    if not (f_ref > 0.0 and len(rng) == 2 and 0.0 < rng[0] <= rng[1]):
        raise CalibrationError(
            f'{where}: fit needs reference_frequency_hz > 0 and frequency_range_hz [lo, hi]'
        )

    def path(name: str) -> PathFit:
        a = _floats(fit, f'{name}_log_magnitude', where)
        p = _floats(fit, f'{name}_phase_rad', where)
        if max(len(a), len(p)) > MAX_DEGREE + 1:
            raise CalibrationError(f'{where}: the {name} fit has more than {MAX_DEGREE + 1} terms')
        return PathFit(f_ref, (rng[0], rng[1]), tuple(a), tuple(p))

    meta_keys = ('unit', 'rig', 'date_utc', 'commit', 'drive', 'excitation')
    corr = EolCorrection(
        frequencies_hz=tuple(f),
        actuator_ratio=rc,
        passive_ratio=rx,
        reference_actuator_ratio=gc,
        reference_passive_ratio=gx,
        actuator=path('actuator'),
        passive=path('passive') if rx else PathFit(),
        rig_temperature_c=rig_c,
        meta={k: str(d[k]) for k in meta_keys if k in d},
    )
    if not (math.isfinite(rig_c) and -40.0 <= rig_c <= 125.0):
        raise CalibrationError(f'{where}: rig_temperature_c {rig_c:g} degC: expected -40 to 125')
    _check_fit(corr, where)
    lo, hi = 1.0 / MAX_CORRECTION, MAX_CORRECTION
    grid = np.geomspace(rng[0], rng[1], 16)
    for g in grid:
        for name, fitp in (('actuator', corr.actuator), ('passive', corr.passive)):
            if not lo <= abs(fitp.at(g)) <= hi:
                raise CalibrationError(
                    f'{where}: the {name} fit leaves {lo:g} .. {hi:g} at {g:.3g} Hz'
                )
    return corr
