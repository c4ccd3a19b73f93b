"""Learning and removing the tooth-pitch errors of the crank wheel (fuel cut only).

Why only in fuel cut
--------------------
Per-tooth period averages at a steady firing speed cannot tell the wheel's
pitch errors from the engine's own speed ripple: both repeat every revolution.
A table learned that way removes the firing order it is meant to measure (and
adds errors at other speeds). During a fuel cut (coast-down, no combustion)
two known effects remain, and both are separated here:

(a) Reciprocating inertia. With no torque, ``(1/2) J(theta) w^2`` is constant,
    so ``w ~ J(theta)^(-1/2)``: a speed ripple independent of the speed,
    to first order ``eps(theta) = -(J(theta) - mean J) / (2 mean J)``, with
    ``J(theta) = J0 + m_rec sum_i (ds_i/dtheta)^2`` from the slider-crank
    kinematics. It looks exactly like a tooth error, so its pattern (from the
    engine geometry) is subtracted (:func:`inertia_angle_pattern`).
(b) Compression (motoring) torque. Its energy ripple ``dE(theta)`` gives a
    relative speed ripple ``dE / (J w^2)``: the apparent angle error scales
    as ``1 / w^2``. Each tooth's apparent error is regressed against
    ``1 / w_mean^2`` over the coast-down speed range; the intercept (infinite
    speed) is the tooth error.

Apparent error of a tooth
-------------------------
For each revolution ``r`` a cubic through the tooth-0 times of revolutions
``r-1 .. r+2`` (at angles ``2 pi m``) gives the smooth trend angle; the
apparent error of tooth ``j`` is ``trend(t_rj) - j pitch``. With
``w = W (1 + eps(theta))`` it is ``delta_j - P(theta_j) + const``, where
``P = integral eps dtheta`` (zero mean), so ``delta_j = apparent + P + const``.
Corrections are kept with zero mean: a common offset of all teeth is a shift
of ``tooth0_angle_deg``, which no speed signal can see.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from acm_estimator.core.crank_state import CrankPoints
from acm_estimator.core.errors import LearningError, ToothTableError
from acm_estimator.core.settings import EstimatorSettings
from acm_model.engine import INLINE4_THROWS_RAD, crank_train_inertia
from acm_model.params import load_yaml_section

__all__ = [
    'EngineGeometry',
    'ToothErrorLearner',
    'ToothTable',
    'crank_inertia',
    'inertia_angle_pattern',
    'inertia_speed_ripple',
    'load_tooth_table',
    'save_tooth_table',
]

TWO_PI = 2.0 * math.pi
INLINE4_THROWS = INLINE4_THROWS_RAD  # crank throws of an inline 4 [rad] (acm_model.engine)


@dataclass(frozen=True)
class EngineGeometry:
    """Crank-train geometry and inertias (inline 4).

    Attributes
    ----------
    stroke_m : float
        Piston stroke [m] (crank radius r = stroke / 2).
    conrod_m : float
        Connecting-rod length [m].
    reciprocating_mass_kg : float
        Reciprocating mass per cylinder [kg].
    crank_inertia_kg_m2 : float
        Rotating inertia J0 [kg m^2].
    """

    stroke_m: float = 0.086
    conrod_m: float = 0.1435
    reciprocating_mass_kg: float = 0.6
    crank_inertia_kg_m2: float = 0.2

    @classmethod
    def from_settings(cls, settings: EstimatorSettings) -> EngineGeometry:
        """The geometry fields of ``settings``."""
        return cls(
            settings.stroke_m,
            settings.conrod_m,
            settings.reciprocating_mass_kg,
            settings.crank_inertia_kg_m2,
        )


def crank_inertia(angle_rad: np.ndarray | float, geometry: EngineGeometry) -> np.ndarray:
    """Angle-dependent inertia of the crank train, ``J0 + m_rec sum_i (ds_i/dtheta)^2``.

    Parameters
    ----------
    angle_rad : array_like
        Crank angle, 0 at cylinder-1 TDC [rad].
    geometry : EngineGeometry
        Crank train.

    Returns
    -------
    numpy.ndarray
        J(theta) [kg m^2].

    Notes
    -----
    :func:`acm_model.engine.crank_train_inertia`, the simulator's own formula.
    """
    return crank_train_inertia(
        angle_rad,
        crank_radius_m=geometry.stroke_m / 2.0,
        conrod_length_m=geometry.conrod_m,
        reciprocating_mass_kg=geometry.reciprocating_mass_kg,
        rotating_inertia_kg_m2=geometry.crank_inertia_kg_m2,
        throws_rad=INLINE4_THROWS,
    )


_GRID = 1024


def _ripple_fourier(geometry: EngineGeometry) -> np.ndarray:
    th = np.arange(_GRID) * (TWO_PI / _GRID)
    inv = crank_inertia(th, geometry) ** -0.5
    eps = inv / inv.mean() - 1.0
    return np.fft.rfft(eps) / _GRID


def inertia_speed_ripple(angle_rad: np.ndarray | float, geometry: EngineGeometry) -> np.ndarray:
    """Relative speed ripple ``eps(theta)`` of a torque-free crank train.

    ``w(theta) = W (1 + eps(theta))`` with ``w ~ J(theta)^(-1/2)`` (energy
    conservation), ``eps`` of zero mean over the angle; to first order
    ``eps = -(J - mean J) / (2 mean J)``.

    Parameters
    ----------
    angle_rad : array_like
        Crank angle, 0 at cylinder-1 TDC [rad].
    geometry : EngineGeometry
        Crank train.

    Returns
    -------
    numpy.ndarray
        eps [1].
    """
    th = np.asarray(angle_rad, dtype=float)
    inv = crank_inertia(th, geometry) ** -0.5
    grid = np.arange(_GRID) * (TWO_PI / _GRID)
    return inv / np.mean(crank_inertia(grid, geometry) ** -0.5) - 1.0


def inertia_angle_pattern(angle_rad: np.ndarray | float, geometry: EngineGeometry) -> np.ndarray:
    """``P(theta) = integral eps dtheta`` (zero mean): the apparent tooth error it causes.

    A constant-speed trend fitted to the crank of :func:`inertia_speed_ripple`
    sees each tooth ``-P(theta)`` [rad] away from where it is.

    Parameters
    ----------
    angle_rad : array_like
        Crank angle, 0 at cylinder-1 TDC [rad].
    geometry : EngineGeometry
        Crank train.

    Returns
    -------
    numpy.ndarray
        P [rad].
    """
    th = np.asarray(angle_rad, dtype=float)
    e = _ripple_fourier(geometry)
    k = np.arange(1, e.size)
    coef = e[1:] / (1j * k)
    return 2.0 * np.real(np.exp(1j * np.multiply.outer(th, k)) @ coef)


@dataclass(frozen=True)
class ToothTable:
    """Per-tooth angle corrections of a crank wheel.

    Attributes
    ----------
    correction_rad : tuple of float
        For each tooth ``j`` (0 = first after the gap), the true angle of its
        edge minus the nominal ``tooth0_angle_deg + pitch j`` [rad]; mean zero.
    teeth_per_rev, missing_teeth : int
        The wheel (60 and 2 for a 60-2 wheel).
    tooth0_angle_deg : float
        Crank angle of tooth 0 the table was made for [deg].
    revolutions_used : int
        Revolutions the table was learned from (0 if not learned).
    rpm_min, rpm_max : float
        Speed range of those revolutions [rev/min] (NaN if not learned).
    method : str
        How the table was made, one line.
    """

    correction_rad: tuple[float, ...]
    teeth_per_rev: int = 60
    missing_teeth: int = 2
    tooth0_angle_deg: float = 270.0
    revolutions_used: int = 0
    rpm_min: float = math.nan
    rpm_max: float = math.nan
    method: str = ''

    def check_wheel(self, settings: EstimatorSettings, origin: str = 'tooth table') -> None:
        """Raise :class:`ToothTableError` when the table is not for the wheel of ``settings``."""
        if (self.teeth_per_rev, self.missing_teeth) != (
            settings.teeth_per_rev,
            settings.missing_teeth,
        ):
            raise ToothTableError(
                f'{origin}: made for a {self.teeth_per_rev}-{self.missing_teeth} wheel, '
                f'the decoder has {settings.teeth_per_rev}-{settings.missing_teeth}'
            )
        if abs(self.tooth0_angle_deg - settings.tooth0_angle_deg) > 1e-6:
            raise ToothTableError(
                f'{origin}: made for tooth0_angle_deg = {self.tooth0_angle_deg:g}, '
                f'the decoder has {settings.tooth0_angle_deg:g}'
            )
        if len(self.correction_rad) != settings.teeth_present:
            raise ToothTableError(
                f'{origin}: {len(self.correction_rad)} corrections for '
                f'{settings.teeth_present} teeth'
            )


_TABLE_KEYS = (
    'teeth_per_rev',
    'missing_teeth',
    'tooth0_angle_deg',
    'revolutions_used',
    'rpm_min',
    'rpm_max',
    'method',
    'correction_rad',
)


def save_tooth_table(table: ToothTable, path: str | Path) -> None:
    """Write ``table`` as YAML with a header comment.

    Parameters
    ----------
    table : ToothTable
        The table.
    path : str or Path
        File to write (replaced).
    """
    path = Path(path)
    pitch = 360.0 / table.teeth_per_rev
    header = [
        '# ACM crank tooth-pitch error table (acm_estimator.core.tooth_learning)',
        f'# wheel: {table.teeth_per_rev}-{table.missing_teeth}, tooth 0 (first tooth after the '
        f'gap) at crank angle {table.tooth0_angle_deg:g} deg',
        '# correction_rad[j]: true angle of the edge of tooth j minus its nominal angle',
        f'#   tooth0_angle_deg + {pitch:g} j [rad], mean zero; the decoder adds it.',
        f'# revolutions used: {table.revolutions_used}'
        + (
            f' ({table.rpm_min:.0f} to {table.rpm_max:.0f} rev/min)'
            if math.isfinite(table.rpm_min)
            else ''
        ),
        f'# method: {table.method or "not stated"}',
    ]
    body = {
        'teeth_per_rev': int(table.teeth_per_rev),
        'missing_teeth': int(table.missing_teeth),
        'tooth0_angle_deg': float(table.tooth0_angle_deg),
        'revolutions_used': int(table.revolutions_used),
        'rpm_min': None if not math.isfinite(table.rpm_min) else float(table.rpm_min),
        'rpm_max': None if not math.isfinite(table.rpm_max) else float(table.rpm_max),
        'method': str(table.method),
        'correction_rad': [float(x) for x in table.correction_rad],
    }
    text = yaml.safe_dump(
        {'tooth_table': body}, default_flow_style=None, sort_keys=False, width=99
    )
    path.write_text('\n'.join(header) + '\n' + text, encoding='utf-8')


def load_tooth_table(path: str | Path) -> ToothTable:
    """Read a table written by :func:`save_tooth_table`.

    Raises
    ------
    ToothTableError
        One line naming the file and the problem (missing, not YAML, a key
        missing or of the wrong type, a correction not finite or too large).
    """
    path = Path(path)
    data = load_yaml_section(path, 'tooth_table', error=ToothTableError)
    missing = [
        k
        for k in ('teeth_per_rev', 'missing_teeth', 'tooth0_angle_deg', 'correction_rad')
        if k not in data
    ]
    if missing:
        raise ToothTableError(f'{path}: missing key {missing[0]!r}')
    unknown = sorted(set(data) - set(_TABLE_KEYS))
    if unknown:
        raise ToothTableError(f'{path}: unknown key {unknown[0]!r}')

    def num(key: str, default: float = math.nan) -> float:
        v = data.get(key, default)
        if v is None:
            return math.nan
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise ToothTableError(f'{path}: {key} must be a number, got {v!r}')
        return float(v)

    n_teeth, n_missing = num('teeth_per_rev'), num('missing_teeth')
    if not (n_teeth.is_integer() and n_missing.is_integer() and 0 < n_missing < n_teeth):
        raise ToothTableError(
            f'{path}: teeth_per_rev and missing_teeth must be whole numbers '
            f'with 0 < missing_teeth < teeth_per_rev'
        )
    corr = data['correction_rad']
    n = int(n_teeth - n_missing)
    if not isinstance(corr, list) or len(corr) != n:
        raise ToothTableError(f'{path}: correction_rad must be a list of {n} numbers')
    vals = []
    for i, v in enumerate(corr):
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ToothTableError(
                f'{path}: correction_rad[{i}] must be a finite number, got {v!r}'
            )
        if abs(v) > 0.25 * TWO_PI / n_teeth:
            raise ToothTableError(f'{path}: correction_rad[{i}] = {v!r} exceeds a quarter pitch')
        vals.append(float(v))
    method = data.get('method', '')
    return ToothTable(
        tuple(vals),
        int(n_teeth),
        int(n_missing),
        num('tooth0_angle_deg'),
        int(num('revolutions_used', 0.0)),
        num('rpm_min'),
        num('rpm_max'),
        str(method) if method is not None else '',
    )


class ToothErrorLearner:
    """Accumulates fuel-cut revolutions and regresses the tooth errors out of them.

    Parameters
    ----------
    settings : EstimatorSettings, optional
        Wheel, engine geometry and learning range; defaults if omitted.
    subtract_inertia : bool, optional
        Subtract the reciprocating-inertia pattern (effect a). Off only to show
        what it does.
    regress_compression : bool, optional
        Regress on ``1 / w^2`` and keep the intercept (effect b); off: plain
        average of the apparent errors.

    Notes
    -----
    Memory is constant: per tooth the sums of ``y``, ``x y`` and, shared,
    ``x``, ``x^2`` and the count (``x = 1 / W_r^2``, ``y`` = apparent error).
    """

    def __init__(
        self,
        settings: EstimatorSettings | None = None,
        *,
        subtract_inertia: bool = True,
        regress_compression: bool = True,
    ) -> None:
        self.settings = settings if settings is not None else EstimatorSettings()
        s = self.settings
        self.subtract_inertia = subtract_inertia
        self.regress_compression = regress_compression
        self._n = s.teeth_present
        self._nominal = np.arange(self._n) * s.pitch_rad
        psi = math.radians(s.tooth0_angle_deg) + self._nominal
        self._pattern = inertia_angle_pattern(psi, EngineGeometry.from_settings(s))
        self._wmin = s.learn_rpm_min * TWO_PI / 60.0
        self._wmax = s.learn_rpm_max * TWO_PI / 60.0
        self.reset()

    def reset(self) -> None:
        """Forget everything learned."""
        self._sx = 0.0
        self._sxx = 0.0
        self._count = 0
        self._sy = np.zeros(self._n)
        self._sxy = np.zeros(self._n)
        self._w_lo = math.inf
        self._w_hi = 0.0
        self._restart()
        self._cut_revs = 0

    def _restart(self) -> None:
        self._key: tuple[int, int] | None = None  # (epoch, revolution) being filled
        self._times = np.full(self._n, -1, dtype=np.int64)
        self._done: list[tuple[np.ndarray, bool]] = []  # consecutive complete revolutions

    @property
    def revolutions(self) -> int:
        """Revolutions accumulated so far."""
        return self._count

    @property
    def rpm_range(self) -> tuple[float, float]:
        """Lowest and highest mean speed of the revolutions used [rev/min]."""
        if not self._count:
            return (math.nan, math.nan)
        return (self._w_lo * 60.0 / TWO_PI, self._w_hi * 60.0 / TWO_PI)

    def ready(self) -> bool:
        """True when enough revolutions (and speed spread, if regressing) were seen."""
        s = self.settings
        if self._count < s.learn_min_revolutions:
            return False
        return not self.regress_compression or self._w_hi >= s.learn_min_speed_ratio * self._w_lo

    def add_points(self, points: CrankPoints, *, fuel_cut: bool) -> int:
        """Feed the confirmed tooth points of one block.

        Parameters
        ----------
        points : CrankPoints
            Points from :meth:`CrankDecoder.process_block` (raw tooth times are
            used with the nominal angles, whatever table the decoder applies).
        fuel_cut : bool
            The ECU's fuel-cut flag for this block; revolutions touching a
            block without fuel cut are not used.

        Returns
        -------
        int
            Revolutions added to the regression by this call.
        """
        if not fuel_cut:
            self._cut_revs = 0
            self._restart()
            return 0
        added = 0
        n = self._n
        for t, j, rev, ep in zip(
            points.t_ns.tolist(),
            points.tooth.tolist(),
            points.revolution.tolist(),
            points.epoch.tolist(),
            strict=True,
        ):
            key = (ep, rev)
            if key != self._key:
                complete = self._key is not None and bool(np.all(self._times >= 0))
                contiguous = (
                    self._key is not None
                    and ep == self._key[0]
                    and rev == self._key[1] + 1
                    and j == 0
                )
                if complete and contiguous:
                    self._cut_revs += 1
                    usable = self._cut_revs > self.settings.learn_settle_revolutions
                    self._done.append((self._times.copy(), usable))
                    if len(self._done) > 3:
                        del self._done[0]
                    if len(self._done) == 3:
                        added += self._use(t)
                else:
                    self._done = []
                self._key = key
                self._times[:] = -1
            if 0 <= j < n:
                self._times[j] = t
        return added

    def _use(self, t_next0: int) -> int:
        (tm1, u1), (tr, u2), (tp1, u3) = self._done
        if not (u1 and u2 and u3):
            return 0
        anchors = np.array([tm1[0], tr[0], tp1[0], t_next0], dtype=np.int64)
        tau_a = (anchors - tr[0]) * 1e-9
        w = TWO_PI / tau_a[2]
        if not self._wmin <= w <= self._wmax:
            return 0
        ang_a = TWO_PI * np.arange(-1.0, 3.0)
        tau = (tr - tr[0]) * 1e-9
        trend = np.zeros(tau.shape)
        for m in range(4):
            lm = np.ones(tau.shape)
            for q in range(4):
                if q != m:
                    lm *= (tau - tau_a[q]) / (tau_a[m] - tau_a[q])
            trend += ang_a[m] * lm
        y = trend - self._nominal
        if self.subtract_inertia:
            y = y + self._pattern
        y = y - y.mean()
        x = 1.0 / (w * w)
        self._sx += x
        self._sxx += x * x
        self._count += 1
        self._sy += y
        self._sxy += x * y
        self._w_lo = min(self._w_lo, w)
        self._w_hi = max(self._w_hi, w)
        return 1

    def corrections(self) -> np.ndarray:
        """Current estimate of the per-tooth corrections (mean zero) [rad].

        Raises
        ------
        LearningError
            When no revolution was used yet, or the regression is degenerate.
        """
        c = self._count
        if c == 0:
            raise LearningError('tooth learning: no fuel-cut revolution in the learning range yet')
        if self.regress_compression:
            det = c * self._sxx - self._sx * self._sx
            if c < 3 or det <= 1e-12 * (c * self._sxx):
                raise LearningError(
                    'tooth learning: speed range too narrow to separate the compression ripple'
                )
            slope = (c * self._sxy - self._sx * self._sy) / det
            icpt = (self._sy - slope * self._sx) / c
        else:
            icpt = self._sy / c
        return icpt - icpt.mean()

    def table(self) -> ToothTable:
        """The learned table.

        Raises
        ------
        LearningError
            When :meth:`ready` is false (one line saying what is missing).
        """
        s = self.settings
        if not self.ready():
            lo, hi = self.rpm_range
            raise LearningError(
                f'tooth learning: {self._count} revolutions ({lo:.0f} to {hi:.0f} rev/min) of '
                f'{s.learn_min_revolutions} needed with a speed ratio of '
                f'{s.learn_min_speed_ratio:g}'
            )
        lo, hi = self.rpm_range
        parts = ['fuel-cut coast-down']
        if self.subtract_inertia:
            parts.append('reciprocating-inertia pattern subtracted')
        parts.append(
            'compression ripple regressed on 1/w^2, intercept kept'
            if self.regress_compression
            else 'plain average'
        )
        return ToothTable(
            tuple(float(v) for v in self.corrections()),
            s.teeth_per_rev,
            s.missing_teeth,
            s.tooth0_angle_deg,
            self._count,
            lo,
            hi,
            '; '.join(parts),
        )
