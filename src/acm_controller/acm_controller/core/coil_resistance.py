"""Each coil's copper resistance from the amplifier's own voltages and currents (no ROS).

Whatever the magnetic circuit does (the gap, leakage, iron, eddy currents, hysteresis),
a coil's terminal voltage is its resistive drop plus the rate of change of a flux
linkage that stays bounded:

    v = R i + d lambda / dt,

so over any stretch of time ``T`` the mean voltage and the mean current give the
resistance to within the flux's change over that stretch:

    R = (integral v dt - Delta lambda) / integral i dt.

With exponential weights ``w(t) = exp(-(T - t) / tau)`` from the start of the sums
(``t = 0``) the flux term is ``lambda(T) - lambda(0) w(0) - (1 / tau) integral lambda w
dt``; the estimate takes the fluxes from the datasheet's coil inductance at the nominal
gap, ``lambda = L_0 i``: a correction of about 1 % within each firing period (the last block's
flux, not yet returned), whose own error is the coil law's (tens of percent of it).

The drives keep their coils' currents of one sign (each coil pulls; the force is the
difference of two attractions), so ``integral i dt`` grows with ``T`` while ``Delta
lambda`` stays within the flux's range: with exponential weights of time constant
``tau`` the error is at most ``lambda_max / (tau i_mean)``, 0.5 % of 4 ohm with the
idle's 0.06 Wb, 1.5 A and the default 2 s, and far less in steady running, where the flux
returns each
period. No model of the coil enters, so an iron gap or a leakage flux the datasheet lacks
does not bias it, as it biases the runner sensing's gap fit
(:mod:`acm_controller.core.runner_sense`), whose resistance is offered only while that fit
holds. The copper warms over minutes (:mod:`acm_model.temperature`), far slower than
``tau``.

What the estimate includes: the copper, the bridge's conducting switches beyond what the
amplifier's firmware compensates, and the current sensor's gain error (one for one); a
current-sense offset ``i_0`` biases it by ``-R i_0 / i_mean`` (the firmware's auto-zero
leaves about 1 mA: 0.07 %). The amplifier reports the voltage it means each coil to get
(``acm_msgs/CoilSense``), which is the voltage a plan must budget.
"""

from __future__ import annotations

import math

import numpy as np

from acm_controller.core.errors import InputError

__all__ = ['CopperResistance']

MIN_MEAN_CURRENT_A = 0.2
"""Weighted mean current below which a coil's estimate is not offered [A]."""


class CopperResistance:
    """Exponentially weighted ``integral v dt / integral i dt`` of each coil.

    Parameters
    ----------
    time_constant_s : float
        The weights' time constant ``tau`` [s].
    settle_s : float
        Driven time left out at the start [s]: the flux rises from zero and the force
        ramps in, a change of flux no later period returns.
    offer_s : float
        Driven time after the settling before an estimate is offered [s].
    inductance_h : float
        The datasheet's coil inductance at the nominal gap, ``L_0`` [H], for the flux's
        correction (0: none).

    Examples
    --------
    >>> est = CopperResistance(inductance_h=0.012)
    >>> w = 2 * np.pi * 25.0                                   # a coil pulling at 25 Hz
    >>> for k in range(400):                                   # 4 s of 10 ms blocks
    ...     t = (k * 200 + np.arange(200)) / 20e3
    ...     i = 1.5 + np.sin(w * t)
    ...     v = 4.6 * i + 0.02 * w * np.cos(w * t)             # R i + d lambda / dt
    ...     _ = est.update(20e3, v, v, i, i)
    >>> [round(r, 2) for r in est.resistance_ohm()]
    [4.6, 4.6]
    """

    def __init__(
        self,
        *,
        time_constant_s: float = 2.0,
        settle_s: float = 0.5,
        offer_s: float = 2.5,
        inductance_h: float = 0.0,
    ) -> None:
        for name, value in (
            ('time constant', time_constant_s),
            ('settle time', settle_s),
            ('offer time', offer_s),
            ('inductance', inductance_h),
        ):
            if not (math.isfinite(value) and value >= 0.0):
                raise InputError(f'{name} must be >= 0, got {value!r}')
        if time_constant_s <= 0.0:
            raise InputError(f'time constant must be > 0 s, got {time_constant_s!r}')
        self.time_constant_s = float(time_constant_s)
        self.settle_s = float(settle_s)
        self.offer_s = float(offer_s)
        self.inductance_h = float(inductance_h)
        self.reset()

    def reset(self) -> None:
        """Forget everything (a new unit, or the coils' wiring changed)."""
        self._v = np.zeros(2)  # weighted integral of v [V s]
        self._i = np.zeros(2)  # weighted integral of i [A s]
        self._w = 0.0  # weighted time [s]
        self._last_i = np.zeros(2)  # each coil's last current [A]
        self._first_i = np.zeros(2)  # the first current of the sums, times its weight [A]
        #: Driven time taken in since the last reset [s] (the settling included).
        self.driven_s = 0.0

    def update(self, rate_hz: float, voltage_1_v, voltage_2_v, current_1_a, current_2_a) -> bool:
        """Take one block of a driven amplifier (the caller skips idle and fail-safe blocks).

        Returns False (and takes nothing) for a block whose arrays are empty, of unequal
        lengths or not finite.
        """
        v = (np.asarray(voltage_1_v, dtype=float), np.asarray(voltage_2_v, dtype=float))
        i = (np.asarray(current_1_a, dtype=float), np.asarray(current_2_a, dtype=float))
        n = v[0].size
        if not (math.isfinite(rate_hz) and rate_hz > 0.0) or n == 0:
            return False
        if any(a.ndim != 1 or a.size != n or not np.all(np.isfinite(a)) for a in (*v, *i)):
            return False
        dt = 1.0 / float(rate_hz)
        duration = n * dt
        self.driven_s += duration
        if self.driven_s <= self.settle_s:
            return True
        decay = math.exp(-duration / self.time_constant_s)
        first = self._w == 0.0
        for k in range(2):
            self._first_i[k] = (float(i[k][0]) if first else self._first_i[k]) * decay
            self._v[k] = self._v[k] * decay + float(np.sum(v[k])) * dt
            self._i[k] = self._i[k] * decay + float(np.sum(i[k])) * dt
            self._last_i[k] = float(i[k][-1])
        self._w = self._w * decay + duration
        return True

    def mean_current_a(self) -> tuple[float, float]:
        """Each coil's weighted mean current [A] (NaN before the first block)."""
        if self._w <= 0.0:
            return (math.nan, math.nan)
        return (float(self._i[0] / self._w), float(self._i[1] / self._w))

    def resistance_ohm(self) -> tuple[float, float] | None:
        """Each coil's resistance [ohm]; None before ``settle_s + offer_s`` of driven time.

        A coil whose weighted mean current is under :data:`MIN_MEAN_CURRENT_A` (it hardly
        conducts) gives NaN.
        """
        if self.driven_s < self.settle_s + self.offer_s or self._w <= 0.0:
            return None
        out = []
        for k in range(2):
            mean_i = self._i[k] / self._w
            if mean_i < MIN_MEAN_CURRENT_A:
                out.append(math.nan)
                continue
            flux_change = self.inductance_h * (
                self._last_i[k] - self._first_i[k] - self._i[k] / self.time_constant_s
            )
            out.append(float((self._v[k] - flux_change) / self._i[k]))
        return (out[0], out[1])
