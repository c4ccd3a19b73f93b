"""Settings of the estimator core: one frozen dataclass, every field with unit and range.

The ROS node declares one parameter per field of :class:`EstimatorSettings`
from the same metadata (:func:`acm_model.settings.setting_info`) and builds the
object with :func:`acm_model.settings.settings_from_mapping`, which calls
:meth:`EstimatorSettings.validate` for the rules that tie fields together.

Conventions (shared with the engine simulator)
----------------------------------------------
Cycle crank angle ``theta`` in [0, 4 pi) rad, 0 at cylinder-1 TDC of firing;
crank revolution angle = ``theta mod 2 pi``. The edge of tooth ``j`` (j = 0 the
first tooth after the gap) is at revolution angle ``tooth0_angle_deg +
pitch j``; the cam edge is at cycle angle ``cam_edge_angle_deg``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from acm_estimator.core.errors import EstimatorSettingsError
from acm_model.settings import setting

__all__ = ['EstimatorSettings']


@dataclass(frozen=True)
class EstimatorSettings:
    """All settings of the estimator core (decoder, tooth learning, harmonics, gain map)."""

    # --- tooth wheel and cam ------------------------------------------------------------
    teeth_per_rev: int = setting(
        60,
        unit='1',
        description='tooth pitches per crank revolution, missing teeth included',
        low=12,
        high=360,
    )
    missing_teeth: int = setting(
        2, unit='1', description='teeth removed to mark the reference gap', low=1, high=3
    )
    tooth0_angle_deg: float = setting(
        270.0,
        unit='deg',
        description='crank revolution angle of the edge of the first tooth '
        'after the gap (0 = cylinder-1 TDC)',
        low=0.0,
        high=360.0,
    )
    cam_edge_angle_deg: float = setting(
        630.0,
        unit='deg',
        description='cycle crank angle of the cam edge (one per 720 deg)',
        low=0.0,
        high=720.0,
    )
    cam_tolerance_deg: float = setting(
        45.0,
        unit='deg',
        description='largest deviation of a cam edge from its expected '
        'crank angle that still counts as the cam edge',
        low=1.0,
        high=170.0,
    )
    timer_resolution_ns: int = setting(
        1000,
        unit='ns',
        description='sensor timer tick; edge times are assumed floored to it, '
        'the decoder adds half a tick and widens the tooth-period test by two ticks',
        low=0,
        high=1_000_000,
    )
    # --- decoder fault detection -------------------------------------------------------
    pitch_tolerance: float = setting(
        0.2,
        unit='1',
        description='relative deviation of a tooth period from the same pitch one '
        'revolution before (scaled by the speed trend) that is accepted, beyond two '
        'timer ticks (0.2: 0.83 to 1.2 times the expected period)',
        low=0.02,
        high=0.3,
    )
    gap_ratio_min: float = setting(
        2.4,
        unit='1',
        description='smallest gap-period / neighbour-period ratio of a gap '
        'candidate while searching',
        low=1.5,
    )
    gap_ratio_max: float = setting(
        3.7,
        unit='1',
        description='largest gap-period / neighbour-period ratio of a gap '
        'candidate while searching',
        low=1.5,
    )
    dropout_periods: float = setting(
        4.0,
        unit='1',
        description='silence longer than this many expected tooth periods is a '
        'dropout (signal lost)',
        low=1.5,
        high=100.0,
    )
    min_rpm: float = setting(
        300.0,
        unit='rev/min',
        description='lowest plausible engine speed; below it the state is OUT_OF_RANGE',
        low=10.0,
    )
    max_rpm: float = setting(
        7000.0,
        unit='rev/min',
        description='highest plausible engine speed; above it the state is OUT_OF_RANGE',
        low=100.0,
        high=30000.0,
    )
    max_extrapolation_s: float = setting(
        0.05,
        unit='s',
        description='how far past the last confirmed tooth edge the crank '
        'state is extrapolated with the current mean speed',
        low=0.0,
        high=1.0,
    )
    history_s: float = setting(
        0.5,
        unit='s',
        description='how long decoded tooth points are kept for crank-state look-ups',
        low=0.05,
        high=10.0,
    )
    # --- engine geometry for the tooth-error learning ----------------------------------
    stroke_m: float = setting(
        0.086,
        unit='m',
        description='piston stroke (crank radius = stroke / 2)',
        low=0.0,
        low_exclusive=True,
    )
    conrod_m: float = setting(
        0.1435,
        unit='m',
        description='connecting-rod length, big end to small end',
        low=0.0,
        low_exclusive=True,
    )
    reciprocating_mass_kg: float = setting(
        0.6,
        unit='kg',
        description='reciprocating mass per cylinder (piston, pin, small end)',
        low=0.0,
    )
    crank_inertia_kg_m2: float = setting(
        0.2,
        unit='kg m^2',
        description='rotating inertia J0 of crank, flywheel and what turns with them',
        low=0.0,
        low_exclusive=True,
    )
    # --- tooth-error learning -----------------------------------------------------------
    learn_tooth_errors: bool = setting(
        True, unit='', description='learn the tooth-pitch errors while the ECU reports fuel cut'
    )
    apply_learned_table: bool = setting(
        True, unit='', description='apply a newly learned table when a fuel cut ends'
    )
    learn_rpm_min: float = setting(
        1500.0,
        unit='rev/min',
        description='lowest speed of revolutions used for learning',
        low=300.0,
    )
    learn_rpm_max: float = setting(
        4000.0,
        unit='rev/min',
        description='highest speed of revolutions used for learning',
        low=300.0,
    )
    learn_min_revolutions: int = setting(
        100, unit='1', description='revolutions needed before a learned table is given', low=10
    )
    learn_min_speed_ratio: float = setting(
        1.6,
        unit='1',
        description='highest / lowest learning speed needed to separate the '
        'compression ripple (1/w^2) from the tooth errors',
        low=1.0,
    )
    learn_settle_revolutions: int = setting(
        2,
        unit='1',
        description='revolutions ignored after the fuel cut starts (last combustion events)',
        low=0,
        high=100,
    )
    # --- harmonic analysis --------------------------------------------------------------
    orders: tuple = setting(
        (2.0,),
        unit='1',
        description='engine orders reported (2 = firing order of an inline 4; 4 and 6 optional)',
    )
    nuisance_orders: tuple = setting(
        (4.0, 6.0, 8.0),
        unit='1',
        description='further orders fitted (not reported unless in '
        'orders) so that they do not leak into the reported ones',
    )
    window_deg: float = setting(
        360.0,
        unit='deg',
        description='analysis window, whole firing periods (180, 360, 540 '
        'or 720); a new window ends every 180 deg',
        low=180.0,
        high=720.0,
    )
    average_windows: int = setting(
        1,
        unit='1',
        description='number of consecutive windows whose phasors are averaged',
        low=1,
        high=1000,
    )
    trend_degree: int = setting(
        3,
        unit='1',
        description='degree of the polynomial mean-speed trend removed in each '
        'window (run-up, coast-down)',
        low=1,
        high=5,
    )
    quality_phase_ref_deg: float = setting(
        5.0,
        unit='deg',
        description='phase standard error at which the quality is 0.5',
        low=0.01,
        low_exclusive=True,
    )
    # --- gain map -----------------------------------------------------------------------
    map_rpm_margin: float = setting(
        100.0,
        unit='rev/min',
        description='speeds this far outside the map grid are clamped to '
        'its edge; beyond it the estimate is OUTSIDE_MAP',
        low=0.0,
    )
    map_load_margin: float = setting(
        0.05,
        unit='1',
        description='loads this far outside the map grid are clamped to its '
        'edge; beyond it the estimate is OUTSIDE_MAP',
        low=0.0,
    )

    def validate(self) -> None:
        """Check the rules that tie fields together.

        Raises
        ------
        EstimatorSettingsError
            One line naming the settings that do not fit together.
        """
        pitch = 360.0 / self.teeth_per_rev
        if self.teeth_per_rev - self.missing_teeth < 8:
            raise EstimatorSettingsError(
                f'teeth_per_rev - missing_teeth = {self.teeth_per_rev - self.missing_teeth} '
                'leaves too few teeth'
            )
        gap = self.missing_teeth + 1.0
        if not self.gap_ratio_min < gap < self.gap_ratio_max:
            raise EstimatorSettingsError(
                f'gap_ratio_min ({self.gap_ratio_min:g}) and gap_ratio_max '
                f'({self.gap_ratio_max:g}) must bracket missing_teeth + 1 = {gap:g}'
            )
        if self.gap_ratio_min <= self.missing_teeth:
            raise EstimatorSettingsError(
                f'gap_ratio_min ({self.gap_ratio_min:g}) must exceed missing_teeth '
                f'({self.missing_teeth}) so that one missed tooth is not taken for the gap'
            )
        if self.min_rpm >= self.max_rpm:
            raise EstimatorSettingsError(
                f'min_rpm ({self.min_rpm:g}) must be below max_rpm ({self.max_rpm:g})'
            )
        if self.learn_rpm_min >= self.learn_rpm_max:
            raise EstimatorSettingsError(
                f'learn_rpm_min ({self.learn_rpm_min:g}) must be below learn_rpm_max '
                f'({self.learn_rpm_max:g})'
            )
        if self.conrod_m <= self.stroke_m / 2.0:
            raise EstimatorSettingsError(
                f'conrod_m ({self.conrod_m:g}) must be longer than the crank radius '
                f'({self.stroke_m / 2.0:g} m)'
            )
        if self.cam_tolerance_deg >= 180.0 - pitch:
            raise EstimatorSettingsError(
                f'cam_tolerance_deg ({self.cam_tolerance_deg:g}) must be below 180 deg minus '
                'a pitch, or the two crank revolutions cannot be told apart'
            )
        k = self.window_deg / 180.0
        if abs(k - round(k)) > 1e-9:
            raise EstimatorSettingsError(
                f'window_deg = {self.window_deg:g} is not a whole number of firing periods '
                '(180 deg)'
            )
        for name in ('orders', 'nuisance_orders'):
            values = getattr(self, name)
            for v in values:
                if (
                    isinstance(v, bool)
                    or not isinstance(v, int | float)
                    or not (math.isfinite(v) and v > 0 and abs(2 * v - round(2 * v)) < 1e-9)
                ):
                    raise EstimatorSettingsError(
                        f'{name} must hold positive multiples of 0.5, got {v!r}'
                    )
        if not self.orders:
            raise EstimatorSettingsError('orders must name at least one engine order')
        if len(set(self.orders)) != len(self.orders):
            raise EstimatorSettingsError(f'orders has repeated values: {self.orders!r}')
        n_fit = len(self.fit_orders) * 2 + self.trend_degree + 1
        n_points = self.window_deg / pitch * (1.0 - self.missing_teeth / self.teeth_per_rev)
        if n_fit > 0.6 * n_points:
            raise EstimatorSettingsError(
                f'{n_fit} fitted coefficients are too many for {int(n_points)} tooth edges per '
                'window: fewer orders or a longer window_deg'
            )

    @property
    def fit_orders(self) -> tuple[float, ...]:
        """Orders fitted in each window: the reported ones first, then the nuisance ones."""
        out = [float(o) for o in self.orders]
        out += [float(o) for o in self.nuisance_orders if float(o) not in out]
        return tuple(out)

    @property
    def pitch_rad(self) -> float:
        """Angle of one tooth pitch [rad]."""
        return 2.0 * math.pi / self.teeth_per_rev

    @property
    def teeth_present(self) -> int:
        """Teeth on the wheel, i.e. tooth edges per revolution [1]."""
        return self.teeth_per_rev - self.missing_teeth
