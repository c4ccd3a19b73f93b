"""Runner position from the coils' own voltages and currents (self-sensing, no ROS).

The coil amplifier reports each coil's terminal voltage (the mean over each
sample period, an integrating ADC) and current (``acm_msgs/CoilSense``). With
the coil law of :mod:`acm_model.actuator`, ``L(g) = L_0 g_0 / g``, the flux
linkage of coil k is

    lambda_k = L(g_k) i_k = C i_k / g_k,        C = L_0 g_0,
    d lambda_k / dt = v_k - R i_k,

so integrating ``v - R i`` gives the flux, and the flux and the current give
the gap: ``g_k = C i_k / lambda_k``. The gaps of the two coils are
complementary (``g_1 + g_2 = 2 g_0``, one rigid runner between the poles),
which fixes the two unknown integration constants (and any slow drift, e.g.
a coil resistance a little off) block by block:

    C i_1 / (Lambda_1 + e_1) + C i_2 / (Lambda_2 + e_2) = 2 g_0     (every sample)

solved for ``(e_1, e_2)`` by Gauss-Newton, with a weak prior on ``e = 0``
for blocks whose currents do not vary enough to separate the two. The runner
displacement ``x_r = g_0 - g_1 = g_2 - g_0`` is the current-weighted mean of
both coils' answers. Where both coils carry almost no current (controller
off) there is nothing to sense and no position is returned; the amplifier's
in-situ carrier (``acm-gain-map insitu``) is the tool for that case.

This is how the controller sees how far the runner really comes from its
plan (:class:`~acm_controller.core.controller.Controller`): the static offset
of the runner under the mean chamber pressure and the motion at the engine's
other orders and the roll mode, which the current-driven actuator's negative
stiffness amplifies.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from acm_controller.core import numeric_kernels as nk
from acm_controller.core.errors import InputError
from acm_model.actuator import magnetic_stiffness
from acm_model.params import ActuatorParams

__all__ = ['RunnerObserver', 'RunnerSensing', 'RunnerTrack']

_GN_STEPS = 6
_PRIOR_REL = 1e-3  # weight of the e = 0 prior, relative to the data's normal matrix
_GAP_TOL = 1e-7  # [m] Gauss-Newton stop on the largest gap correction
_R_GAIN = 0.5  # [1] share of a block's fitted resistance error taken into R
_R_STEP = 0.03  # [1] largest resistance change per block, fraction of R
_LEARN_LIMIT_M = 600e-6  # [m] a block missing the plan by more than this is not learned from
_JUMP_M = 50e-6  # [m] largest runner step between blocks (the runner has mass)
_MAX_RESIDUAL_M = 20e-6  # [m] RMS disagreement of the two gaps beyond which a fit is refused
_NOT_FOLLOWED = ('residual', 'jump', 'beyond_poles')
"""Refusals of a driven block: no free runner fits it (the runner on a pole, or a coil or
sensor the gap fit cannot explain: which one, the contact test decides)."""
_CONVERGED_FITS = 30  # [1] fitted blocks before the fitted R and C are offered to the planner
_HEALTH_BLOCKS = 50  # [1] recent driven blocks over which the fit's health is judged
_HEALTH_REFUSED = 0.1  # [1] largest share of them refused as unexplained or contact
_CONTACT_SWING_A = 0.01  # [A] smallest RMS current variation in a window whose slope is judged
_CONTACT_LINEAR = 0.1  # [1] largest RMS misfit of the flux regression, share of the flux's RMS
_CONTACT_AGREE = 0.10  # [1] the two coils' gaps of a contact add up to 2 g_0 within this share
_CONTACT_MIN_SAMPLES = 32  # [1] fewest samples of a window of the contact test
_CONTACT_WINDOW_S = 2.5e-3  # [s] windows of the contact test (a runner slamming into a pole
# rests on it a few ms per cycle)


def _window_slope(lam: np.ndarray, q: np.ndarray, i: np.ndarray) -> float:
    """Incremental inductance of one coil over one window [H], NaN if not observable.

    The flux regressed on ``[1, i, q]`` (:meth:`RunnerObserver.incremental_inductance_h`).
    """
    ik = i - np.mean(i)
    swing = float(np.sqrt(np.mean(ik * ik)))
    if not swing >= _CONTACT_SWING_A:
        return math.nan
    qk = q - np.mean(q)
    qs = float(np.sqrt(np.mean(qk * qk))) or 1.0
    a = np.column_stack((ik / swing, qk / qs))
    lk = lam - np.mean(lam)
    coef, *_ = np.linalg.lstsq(a, lk, rcond=None)
    miss = lk - a @ coef
    if float(np.sqrt(np.mean(miss * miss))) > _CONTACT_LINEAR * float(np.sqrt(np.mean(lk * lk))):
        return math.nan  # no one inductance explains the flux: the gap moves (a free runner)
    return float(coef[0]) / swing


@dataclass(frozen=True)
class RunnerTrack:
    """Runner displacement sensed over one block.

    Attributes
    ----------
    start_ns : int
        Time of the first sample [ns].
    rate_hz : float
        Sample rate [Hz].
    runner_m : numpy.ndarray
        Sensed relative runner displacement x_r at each sample [m] (positive
        towards coil 1); NaN where neither coil carries enough current.
    residual_m : float
        RMS of the two coils' disagreement ``g_1 + g_2 - 2 g_0`` after the fit [m].
    """

    start_ns: int
    rate_hz: float
    runner_m: np.ndarray
    residual_m: float

    @property
    def valid_fraction(self) -> float:
        """Fraction of the samples with a sensed position [1]."""
        return float(np.mean(np.isfinite(self.runner_m))) if self.runner_m.size else 0.0


class RunnerObserver:
    """Flux-linkage observer of both coils; one :meth:`update` per sense block.

    Parameters
    ----------
    actuator : ActuatorParams
        Table 3 parameters (R, L_0, g_0).
    min_current_a : float
        Smallest coil current that contributes to the gap fit [A].
    position_current_a : float
        Smallest coil current whose gap gives a position sample [A] (below it a
        small flux error is a large gap error).

    Examples
    --------
    >>> from acm_model.params import load_actuator_params
    >>> act = load_actuator_params()
    >>> obs = RunnerObserver(act)
    >>> n, fs = 200, 20000.0
    >>> i = np.full(n, 1.0)
    >>> v = np.full(n, act.coil_resistance_ohm * 1.0)   # steady current, runner centred
    >>> track = obs.update(0, fs, v, v, i, i)
    >>> abs(float(np.nanmax(np.abs(track.runner_m)))) < 1e-9
    True
    """

    def __init__(
        self,
        actuator: ActuatorParams,
        *,
        min_current_a: float = 0.02,
        position_current_a: float = 0.1,
    ) -> None:
        if not math.isfinite(min_current_a) or min_current_a <= 0.0:
            raise InputError(f'minimum sensing current must be > 0 A, got {min_current_a!r}')
        self.actuator = actuator
        self.min_current_a = float(min_current_a)
        self.position_current_a = float(position_current_a)
        self._c = actuator.coil_inductance_h * actuator.nominal_gap_m  # C = L_0 g_0 [H m]
        self._flux: np.ndarray | None = None  # flux linkage at _next_ns [Wb]
        self._pending: tuple[np.ndarray, np.ndarray] | None = None  # last (v, i), both coils
        self._next_ns: int | None = None
        self._last_x: float | None = None
        self._r = np.full(2, actuator.coil_resistance_ohm)
        self._block: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # (lam, q, i)
        self._rate = 0.0  # of the block [Hz]
        #: Blocks whose gap fit was taken into the resistances and the coil constant.
        self.fits = 0
        #: Fits since the flux integration last (re)started (from the centred runner).
        self.fits_since_start = 0
        #: Why the last :meth:`update` sensed nothing: '' (it did), 'malformed',
        #: 'current' (a coil below the sensing current), 'residual' (the coils
        #: disagree), 'jump' (the runner would jump between blocks).
        self.refusal = ''

    def reset(self) -> None:
        """Forget the flux (a gap in the sense stream, the amplifier in fail-safe)."""
        self._flux = self._pending = self._next_ns = None
        self._last_x = None
        self.fits_since_start = 0

    def update(
        self, start_ns: int, rate_hz: float, voltage_1_v, voltage_2_v, current_1_a, current_2_a
    ) -> RunnerTrack | None:
        """Take one sense block; the sensed runner track, or None without enough current.

        Blocks must follow each other without a gap; a block that does not
        start where the previous one ended restarts the flux integration. A
        malformed block (rate not > 0, arrays of different lengths, NaN) is not
        sensed and restarts it too.
        """
        rate = float(rate_hz)
        arrays = [
            np.asarray(a, dtype=float).ravel()
            for a in (voltage_1_v, voltage_2_v, current_1_a, current_2_a)
        ]
        n = arrays[0].size
        if (
            not math.isfinite(rate)
            or rate <= 0.0
            or n == 0
            or any(a.size != n or not np.all(np.isfinite(a)) for a in arrays)
        ):
            self.reset()
            self._block = None
            self.refusal = 'malformed'
            return None
        v = np.vstack(arrays[:2])
        i = np.vstack(arrays[2:])
        dt = 1.0 / rate
        r = self._r
        flux0: np.ndarray | None = None
        if (
            self._next_ns is not None
            and abs(int(start_ns) - self._next_ns) <= 0.5e9 * dt
            and self._flux is not None
            and self._pending is not None
        ):
            pv, pi = self._pending
            flux0 = self._flux + pv * dt - r * 0.5 * (pi + i[:, 0]) * dt
        if flux0 is None:
            # No history: start from the runner centred, the fit corrects it.
            flux0 = self.actuator.coil_inductance_h * i[:, 0]
        # Charge and flux over the block (trapezoid for the current; v is already a
        # period mean).
        lam = np.empty_like(v)
        q = np.empty_like(v)
        nk.integrate_flux(v, i, dt, r, flux0, lam, q)
        self._block = (lam, q, i)
        self._rate = rate
        self._pending = (v[:, -1].copy(), i[:, -1].copy())
        self._next_ns = int(start_ns) + round(n * 1e9 / rate)
        used = np.count_nonzero((i[0] > self.min_current_a) & (i[1] > self.min_current_a))
        if used < 16:
            self._flux = lam[:, -1].copy()
            self.refusal = 'current'
            return None
        p = np.empty(5)  # e_1, e_2 [Wb], dR_1, dR_2 [ohm], dC / C [1]
        resid = self._fit(lam, q, i, p)
        if not resid <= _MAX_RESIDUAL_M:
            # The two coils do not agree on one runner: restart from the centred runner.
            self.reset()
            self.refusal = 'residual'
            return None
        dr, dc = p[2:4], float(p[4])
        c_block = self._c * (1.0 + dc)
        x = np.empty(n)
        flux_end = np.empty(2)
        nk.runner_positions(
            lam,
            q,
            i,
            p,
            c_block,
            self.actuator.nominal_gap_m,
            self.position_current_a,
            x,
            flux_end,
        )
        self._flux = flux_end
        finite = np.flatnonzero(np.isfinite(x))
        if finite.size:
            first, last = float(x[finite[0]]), float(x[finite[-1]])
            if self._last_x is not None and abs(first - self._last_x) > _JUMP_M:
                # The runner cannot jump between blocks: this fit found the wrong flux
                # constants (a coil nearly unpowered for long). Start again, and learn no
                # resistance or coil constant from it.
                self.reset()
                self.refusal = 'jump'
                return None
            self._last_x = last
        # The coil resistances follow the fitted drift slowly (copper warms up), and so
        # does the coil constant.
        self.fits += 1
        self.fits_since_start += 1
        r_nom = self.actuator.coil_resistance_ohm
        step = np.clip(_R_GAIN * dr, -_R_STEP * r_nom, _R_STEP * r_nom)
        self._r = np.clip(r + step, 0.5 * r_nom, 2.0 * r_nom)
        c_nom = self.actuator.coil_inductance_h * self.actuator.nominal_gap_m
        self._c = float(
            np.clip(
                self._c
                + np.clip(_R_GAIN * (c_block - self._c), -_R_STEP * c_nom, _R_STEP * c_nom),
                0.5 * c_nom,
                2.0 * c_nom,
            )
        )
        self.refusal = ''
        return RunnerTrack(int(start_ns), rate, x, resid)

    @property
    def resistance_ohm(self) -> tuple[float, float]:
        """The coil resistances the observer currently uses [ohm]."""
        return float(self._r[0]), float(self._r[1])

    @property
    def coil_constant_h_m(self) -> float:
        """The coil constant ``C = L_0 g_0`` the observer has fitted [H m] (the flux constant)."""
        return float(self._c)

    def incremental_inductance_h(self) -> np.ndarray:
        """Each coil's largest incremental inductance ``d lambda / d i`` in the last block [H].

        The gap fit is not needed: per coil and window of :data:`_CONTACT_WINDOW_S`
        (overlapping by half), the integrated flux linkage is regressed on ``[1, i, q]``
        (q the charge since the block start). The constant
        absorbs the unknown integration constant and, with the current, a current-sense
        offset; the charge absorbs a resistance error (the flux drifts by ``dR q``). The
        slope is ``C / g`` for a runner at rest in gap ``g`` (``L(g) = L_0 g_0 / g``): a
        runner on pole k makes coil k's many times ``L_0``, whatever the sensor offsets
        or a coil constant a few per cent off. NaN for a coil whose current varies by less
        than :data:`_CONTACT_SWING_A` (RMS), or whose flux no one inductance explains (the
        regression misses more than :data:`_CONTACT_LINEAR` of the flux's RMS variation:
        its gap moves, the runner is free; under flux drive a free runner's flux follows
        the plan while its current follows the gap, and their ratio of changes would say
        nothing), in every window; both NaN when the last update integrated no block
        (malformed, or shorter than a window).
        """
        w = self.window_inductances_h()
        out = np.full(2, math.nan)
        for k in range(2):
            finite = w[np.isfinite(w[:, k]), k]
            if finite.size:
                out[k] = float(np.max(finite))
        return out

    def window_inductances_h(self) -> np.ndarray:
        """Both coils' incremental inductances per window of the last block [H], (w, 2).

        See :meth:`incremental_inductance_h` (NaN where not observable; no rows without
        a block).
        """
        if self._block is None:
            return np.full((0, 2), math.nan)
        lam, q, i = self._block
        n = lam.shape[1]
        m = max(_CONTACT_MIN_SAMPLES, round(_CONTACT_WINDOW_S * self._rate))
        if n < m:
            return np.full((0, 2), math.nan)
        starts = sorted({*range(0, n - m + 1, max(m // 2, 1)), n - m})
        out = np.full((len(starts), 2), math.nan)
        for row, s0 in enumerate(starts):
            for k in range(2):
                out[row, k] = _window_slope(
                    lam[k, s0 : s0 + m], q[k, s0 : s0 + m], i[k, s0 : s0 + m]
                )
        return out

    def _fit(self, lam: np.ndarray, q: np.ndarray, i: np.ndarray, p: np.ndarray) -> float:
        """Fit the flux offsets, resistance errors and C that make the gaps complementary.

        Writes ``p = (e_1, e_2, dR_1, dR_2, dC/C)`` [Wb, Wb, ohm, ohm, 1] and returns the
        RMS of ``g_1 + g_2 - 2 g_0`` after the fit [m], over the samples where both
        coils carry at least ``min_current_a`` (:func:`.numeric_kernels.fit_gaps`).
        """
        return float(
            nk.fit_gaps(
                lam,
                q,
                i,
                self.min_current_a,
                self._c,
                self.actuator.nominal_gap_m,
                _GN_STEPS,
                _PRIOR_REL,
                _GAP_TOL,
                p,
            )
        )


class RunnerSensing:
    """What the controller learns from the sensed runner: its correction and its margin.

    Each sense block's runner track (:class:`RunnerObserver`) is compared
    with the runner motion the controller planned for the same instants (the
    windows it sent, :meth:`note_window`). The difference ``r`` teaches

    * the **sensed runner phasors**: per sensed order k (0 = the static
      offset under the mean chamber pressure, 0.5 and 1 = cylinder-to-cylinder
      variation, 4 = the second harmonic of the firing order, ...), an LMS
      step ``Z_k += mu 2 mean(r e^{-j k theta})`` with ``mu = block / learning_s``;
      the plan then contains that motion, and the current shaping compensates
      the gap it causes;
    * the **deviation margin**: ``margin`` times the largest ``|r|`` of the
      last ``hold_s`` of sensed blocks, or ``fast_margin`` times the last
      block's, whichever is larger: the motion the plan still misses (the roll
      mode, random cycle variation, the lag of the estimate in a tip-in), for
      which the stiffness limit must hold
      (:func:`acm_model.actuator.magnetic_stiffness_bound`).

    Parameters
    ----------
    actuator : ActuatorParams
        Table 3 parameters.
    orders : sequence of float
        Sensed orders [1], >= 0.
    learning_s : float
        Time constant of the LMS [s], > 0.
    margin : float
        Factor on the held peak residual [1], >= 0.
    fast_margin : float
        Factor on the last block's peak residual [1], >= 0.
    hold_s : float
        Sensed time over which the peak is held [s], > 0.
    prior_m : float
        Missed motion assumed before the runner has been sensed for ``hold_s``
        [m]: the margin starts at ``margin * prior_m`` and the sensed peaks
        replace it.
    contact_gap_m : float, optional
        The contact test of a driven block that no free runner fits (the coils
        disagree, the runner would jump or lie beyond the poles): a coil whose
        incremental inductance (:meth:`RunnerObserver.incremental_inductance_h`)
        exceeds ``L_0 g_0 / contact_gap_m`` has a gap below this [m], so the
        runner is on (or slamming into) that coil's pole: its missed motion
        counts as the whole travel, which takes the force down at once
        (:attr:`alarm_blocks`). A refused block without that confirmation is a
        residual the coil model cannot explain (a current-sense offset, a coil
        constant off, iron the model lacks): it counts as unsensed
        (:attr:`unexplained_blocks`), the margin going back towards the prior.
        Default ``g_0 / 6`` (the end stops leave g_min = g_0 / 15, plus the iron's
        equivalent gap); 0: no contact test, the rule before it (next).
    alarm_stiffness_n_per_m : float
        Only with ``contact_gap_m`` 0: a refused driven block alarms when the
        magnetic stiffness of its currents at the nominal gap exceeds this
        [N/m] (0: every refused block alarms).
    settle_fits : int
        Fitted blocks after each (re)start of the coils' flux integration that count as
        unsensed, not as missed motion (0: none). A fresh fit starts from the centred
        runner and the first ones can miss the plan by most of the travel with the
        runner where it should be: under the flux drive, whose force does not depend on
        the runner, they took the force down for the first second of a drive. The
        contact test still applies to them.
    """

    def __init__(
        self,
        actuator: ActuatorParams,
        *,
        orders,
        learning_s: float,
        margin: float,
        hold_s: float,
        prior_m: float = 0.0,
        fast_margin: float = 0.0,
        alarm_stiffness_n_per_m: float = 0.0,
        contact_gap_m: float | None = None,
        settle_fits: int = 0,
    ) -> None:
        self.observer = RunnerObserver(actuator)
        self.settle_fits = int(settle_fits)
        if self.settle_fits < 0:
            raise InputError(f'settle fits must be >= 0, got {settle_fits!r}')
        #: Fitted blocks counted as unsensed while the fit settled (``settle_fits``).
        self.settling_blocks = 0
        self.orders = np.asarray(tuple(orders), dtype=float)
        self.learning_s = float(learning_s)
        self.margin = float(margin)
        self.fast_margin = float(fast_margin)
        self.hold_s = float(hold_s)
        self.runner_m = np.zeros(self.orders.size, dtype=complex)
        self.prior_m = float(prior_m)
        self.alarm_stiffness_n_per_m = float(alarm_stiffness_n_per_m)
        self.contact_gap_m = float(
            actuator.nominal_gap_m / 6.0 if contact_gap_m is None else contact_gap_m
        )
        if not (math.isfinite(self.contact_gap_m) and self.contact_gap_m >= 0.0):
            raise InputError(f'contact gap must be >= 0 m, got {contact_gap_m!r}')
        #: Driven blocks the contact test confirmed as the runner on (or slamming into) a
        #: pole face.
        self.alarm_blocks = 0
        #: Driven blocks no free runner fits, without contact: taken as unsensed.
        self.unexplained_blocks = 0
        # The last driven blocks the observer fitted (True) or refused as not followed.
        self._health: deque[bool] = deque(maxlen=_HEALTH_BLOCKS)
        #: The largest incremental inductance of the last block tested for contact,
        #: over L_0 [1] (NaN: not tested, or no coil's current varied enough).
        self.last_contact_ratio = math.nan
        # Held blocks, oldest first: their durations [s] and peak residuals [m].
        self._durations: deque[float] = deque()
        self._peaks: deque[float] = deque()
        self._alarms: deque[bool] = deque()  # (whether each held block was a contact alarm)
        self._travel_m = float(actuator.travel_m)
        self._hold(self.hold_s, self.prior_m)
        self._windows: deque[tuple[int, float, np.ndarray]] = deque(maxlen=6)
        self.sensed_blocks = 0
        self.last_residual_m = math.nan
        #: Active blocks the observer refused, by its reason (see RunnerObserver.refusal).
        self.refused_blocks: dict[str, int] = {}

    def _unseen(self, duration_s: float) -> None:
        """A block without a sensed runner: the margin goes back towards the prior.

        The learned correction is kept (the static offset, for one, stays while
        the force is too small to sense it).
        """
        self._hold(duration_s, self.prior_m)

    def _hold(self, duration_s: float, peak_m: float, *, alarm: bool = False) -> None:
        """Add one block's peak; keep the last ``hold_s`` of them."""
        if duration_s <= 0.0:
            return
        self._durations.append(duration_s)
        self._peaks.append(peak_m)
        self._alarms.append(alarm)
        held = sum(self._durations)
        while len(self._durations) > 1 and held - self._durations[0] >= self.hold_s:
            held -= self._durations.popleft()
            self._peaks.popleft()
            self._alarms.popleft()

    @property
    def alarm_hold_m(self) -> float:
        """The whole travel [m] while a contact alarm is held (the last ``hold_s`` of
        sensed time), else 0: what a monitoring sensing gives the plan's margin."""
        return self._travel_m if any(self._alarms) else 0.0

    def _block_stiffness(self, current_1_a, current_2_a) -> float:
        """Largest magnetic stiffness of a block's currents at the nominal gap [N/m].

        Only for blocks the observer took in (well-formed, equal lengths).
        """
        k = magnetic_stiffness(
            self.observer.actuator,
            np.asarray(current_1_a, dtype=float),
            np.asarray(current_2_a, dtype=float),
            0.0,
        )
        return float(np.max(k))

    def sensed_coil(self) -> tuple[float, float] | None:
        """The fitted coil resistance [ohm] (the larger coil's) and coil constant [H m].

        None until the gap fit has been taken :data:`_CONVERGED_FITS` times (the
        resistance follows at most 3 % a block, so that is well past its settling),
        and while more than :data:`_HEALTH_REFUSED` of the last :data:`_HEALTH_BLOCKS`
        driven blocks were refused as not followed (a fit that keeps failing also
        teaches wrong constants in the blocks it takes); otherwise the last values,
        which an unsensed spell keeps (the copper's temperature changes over minutes).
        """
        obs = self.observer
        if obs.fits < _CONVERGED_FITS or not self._health:
            return None
        refused = self._health.count(False) / len(self._health)
        if refused > _HEALTH_REFUSED:
            return None  # the fit is refused too often to be trusted
        return max(obs.resistance_ohm), obs.coil_constant_h_m

    def _contact(self, current_1_a, current_2_a) -> bool:
        """True when the last block's coils confirm the runner on a pole (contact test).

        Without the test (``contact_gap_m`` 0) the rule before it: a block whose currents'
        stiffness exceeds ``alarm_stiffness_n_per_m``.
        """
        if self.contact_gap_m <= 0.0:
            return self._block_stiffness(current_1_a, current_2_a) > self.alarm_stiffness_n_per_m
        act = self.observer.actuator
        g0, c = act.nominal_gap_m, act.flux_constant_h_m
        w = self.observer.window_inductances_h()
        finite = w[np.isfinite(w)]
        self.last_contact_ratio = (
            float(np.max(finite)) / act.coil_inductance_h if finite.size else math.nan
        )
        for s1, s2 in w:
            for near, far in ((s1, s2), (s2, s1)):
                if not (near * self.contact_gap_m > c and far > 0.0):
                    continue  # this coil's gap is open, or either is not observed
                # The other coil must agree: the two gaps add up to 2 g_0 (a lone steep
                # slope is as often a free runner whose gap moves with the current).
                if abs(c / near + c / far - 2.0 * g0) <= _CONTACT_AGREE * 2.0 * g0:
                    return True
        return False

    @property
    def deviation_m(self) -> float:
        """Stiffness-limit margin for the runner motion the plan misses [m]."""
        if not self._peaks:
            return 0.0
        held = self.margin * max(self._peaks)
        return max(held, self.fast_margin * self._peaks[-1])

    @property
    def offset_m(self) -> float:
        """The learned static runner offset [m] (0 when order 0 is not sensed)."""
        dc = np.flatnonzero(self.orders == 0.0)
        return float(self.runner_m[dc[0]].real) if dc.size else 0.0

    def note_window(self, start_ns: int, rate_hz: float, planned_runner_m: np.ndarray) -> None:
        """Record the runner motion planned for a command window (empty: no plan, zero current)."""
        self._windows.append(
            (int(start_ns), float(rate_hz), np.asarray(planned_runner_m, dtype=float))
        )

    def _planned_at(self, times_ns: np.ndarray) -> np.ndarray:
        """The plan the amplifier followed at each time (the newest window started by then)."""
        out = np.full(times_ns.size, np.nan)
        for start, rate, plan in self._windows:  # oldest first: newer windows take over
            later = times_ns >= start
            out[later] = np.nan
            if plan.size:
                k = np.floor((times_ns - start) * (rate * 1e-9) + 1e-6).astype(np.int64)
                inside = later & (k < plan.size)
                out[inside] = plan[k[inside]]
        return out

    def on_sense(
        self,
        start_ns: int,
        rate_hz: float,
        voltage_1_v,
        voltage_2_v,
        current_1_a,
        current_2_a,
        *,
        active: bool,
        crank,
    ) -> bool:
        """Take one sense block; True when it taught something.

        ``active`` is False when the amplifier was idle or in fail-safe (the
        flux integration restarts); ``crank`` is the controller's
        :class:`~acm_controller.core.force.CrankReference` (None before an
        estimate: nothing is learned then).
        """
        n_in = np.size(current_1_a)
        unseen = n_in / float(rate_hz) if math.isfinite(rate_hz) and rate_hz > 0 else 0.0
        if not active:
            self.observer.reset()
            self._unseen(unseen)
            return False
        track = self.observer.update(
            start_ns, rate_hz, voltage_1_v, voltage_2_v, current_1_a, current_2_a
        )
        travel = self.observer.actuator.travel_m
        if track is not None and float(np.nanmax(np.abs(track.runner_m), initial=0.0)) > travel:
            track = None  # beyond the pole faces: not a runner position, a bad fit
            self.observer.reset()
            self.observer.refusal = 'beyond_poles'
        if track is None:
            why = self.observer.refusal
            self.refused_blocks[why] = self.refused_blocks.get(why, 0) + 1
        if track is not None:
            self._health.append(True)
        elif self.observer.refusal in _NOT_FOLLOWED:
            self._health.append(False)
        if track is None and self.observer.refusal in _NOT_FOLLOWED:
            if self._contact(current_1_a, current_2_a):
                # Driven, no free runner fits the coils, and a coil's inductance says its
                # gap is closed (the runner sits on a pole face or is slamming into one):
                # assume the runner anywhere up to the poles until it is sensed again,
                # which takes the force down at once.
                self._hold(unseen, travel, alarm=True)
                self.alarm_blocks += 1
                return False
            # A residual the coil model cannot explain, not contact: nothing sensed.
            self.unexplained_blocks += 1
        if track is None or crank is None:
            # Too little current to sense (or no crank yet): the magnet pulls little, but
            # what the runner does is unknown, so the margin goes back towards the prior.
            self._unseen(unseen)
            return False
        n = track.runner_m.size
        times = int(start_ns) + np.round(np.arange(n) * (1e9 / track.rate_hz)).astype(np.int64)
        r = track.runner_m - self._planned_at(times)
        ok = np.isfinite(r)
        if np.count_nonzero(ok) < max(16, n // 4):
            self._unseen(unseen)
            return False
        r = r[ok]
        if self.observer.fits_since_start <= self.settle_fits:
            self.settling_blocks += 1
            self._unseen(unseen)
            return False
        duration = n / track.rate_hz
        peak = float(np.max(np.abs(r)))
        self._hold(duration, peak)
        self.sensed_blocks += 1
        self.last_residual_m = track.residual_m
        if peak > _LEARN_LIMIT_M:
            # Too far off to be motion the plan should follow (near a pole, or a bad fit):
            # it widens the margin but is not learned.
            return True
        mu = min(duration / self.learning_s, 1.0)
        theta = np.ascontiguousarray(crank.angle_at(start_ns, n, track.rate_hz)[ok])
        means = np.empty(self.orders.size, dtype=complex)
        nk.harmonic_means(self.orders, np.ascontiguousarray(r), theta, means)
        # (order 0 is the static offset: its mean is real; the others are half of a phasor)
        self.runner_m += mu * np.where(self.orders == 0.0, means.real, 2.0 * means)
        return True
