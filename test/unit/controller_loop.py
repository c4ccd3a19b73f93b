"""Closed loop of a controller core with the time-domain mount model (test helper, no ROS).

The plant is assembled here from :func:`acm_model.mount.state_space` (Eqs. 1-6)
and :func:`acm_model.actuator.maxwell_force` (Eq. 13), independent of
``acm_plant_sim``: the engine displacement ``x(t)`` enters with first-order
hold (the exact solution for a piecewise-linear input), the actuator force with
zero-order hold, updated every step from the coil currents and the simulated
runner position, as an ideal current amplifier would make it. The chassis is
fixed (``y = 0``) and the output is the transmitted force ``F_y``.

The pipeline is that of the graph: at each block boundary the controller gets
the estimate (or crank state) of that instant and commands the window that
starts one block later; the amplifier plays the newest window covering each
sample.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from acm_model.mount import state_space
from acm_model.params import ActuatorParams, MountParams


class MountPlant:
    """Exact discretisation of the mount with an engine-displacement input and Eq. 13 force."""

    def __init__(self, mount: MountParams, actuator: ActuatorParams, rate_hz: float) -> None:
        ss = state_space(mount)
        n, m = ss.b.shape
        h = 1.0 / rate_hz
        aug = np.zeros((n + 2 * m, n + 2 * m))
        aug[:n, :n] = ss.a * h
        aug[:n, n : n + m] = ss.b * h
        aug[n : n + m, n + m :] = np.eye(m)
        e = scipy.linalg.expm(aug)
        self.ad, self.b0, self.b1 = e[:n, :n], e[:n, n : n + m], e[:n, n + m :]
        self.c, self.d = ss.c, ss.d
        self.z = np.zeros(n)
        self.actuator = actuator

    def run(
        self, x: np.ndarray, i1: np.ndarray, i2: np.ndarray, *, force_gain: float = 1.0
    ) -> np.ndarray:
        """Advance over a block; returns F_y [N] per sample. ``force_gain`` mis-scales Eq. 13."""
        a = self.actuator
        km, g0, gmin = a.force_constant_n_m2_per_a2, a.nominal_gap_m, a.min_gap_m
        fy = np.empty(len(x))
        z = self.z
        for k in range(len(x)):
            xr = float(self.c[3] @ z)
            g1 = max(g0 - xr, gmin)
            g2 = max(g0 + xr, gmin)
            f = force_gain * km * (i1[k] ** 2 / g1**2 - i2[k] ** 2 / g2**2)
            u = np.array([x[k], 0.0, 0.0, f])
            x_next = x[k + 1] if k + 1 < len(x) else 2 * x[k] - x[k - 1]
            fy[k] = self.c[1] @ z + self.d[1] @ u
            z = self.ad @ z + self.b0 @ u + self.b1 @ (np.array([x_next, 0.0, 0.0, f]) - u)
        self.z = z
        return fy


@dataclass
class LoopResult:
    """Chassis force of a closed-loop run and the windows the controller sent."""

    time_s: np.ndarray
    force_n: np.ndarray
    windows: list

    def harmonic(
        self, order: float, speed_rad_s: float, *, after_s: float, length_s: float | None = None
    ) -> complex:
        """Complex amplitude of ``order`` of F_y over ``[after_s, after_s + length_s)``."""
        end = self.time_s[-1] + 1.0 if length_s is None else after_s + length_s
        seg = (self.time_s >= after_s) & (self.time_s < end)
        theta = speed_rad_s * self.time_s[seg]
        return complex(2.0 * np.mean(self.force_n[seg] * np.exp(-1j * order * theta)))


def run_loop(
    mount: MountParams,
    actuator: ActuatorParams,
    *,
    engine_phasor_m: complex,
    speed_rad_s: float,
    seconds: float,
    on_block: Callable[[int, float], object],
    on_error: Callable[[int, float, np.ndarray], object] | None = None,
    rate_hz: float = 20000.0,
    block: int = 200,
    force_gain: float = 1.0,
) -> LoopResult:
    """Run a controller against the mount for ``seconds``.

    ``on_block(t_ns, theta)`` is called at each block boundary with the crank
    angle (0 at t = 0, constant speed) and returns the window to queue;
    ``on_error(start_ns, rate, samples)`` gets each block of F_y after it ran.
    The engine moves as ``x(t) = Re(X e^{j 2 theta(t)})`` (firing order).
    """
    plant = MountPlant(mount, actuator, rate_hz)
    windows: list = []
    out = []
    for b in range(round(seconds * rate_hz / block)):
        t_b = b * block / rate_hz
        t_ns = round(t_b * 1e9)
        win = on_block(t_ns, speed_rad_s * t_b % (4 * math.pi))
        if win is not None:
            windows.append(win)
        i1 = np.zeros(block)
        i2 = np.zeros(block)
        for w in windows[-4:]:  # newest window covering the block wins
            off = (t_ns - w.start_time_ns) * w.sample_rate_hz / 1e9
            k = round(off)
            if k >= 0 and k + block <= w.current_1_a.size:
                i1 = w.current_1_a[k : k + block]
                i2 = w.current_2_a[k : k + block]
        t = t_b + np.arange(block) / rate_hz
        x = np.real(engine_phasor_m * np.exp(2j * speed_rad_s * t))
        fy = plant.run(x, i1, i2, force_gain=force_gain)
        out.append(fy)
        if on_error is not None:
            on_error(t_ns, rate_hz, fy)
    force = np.concatenate(out)
    return LoopResult(np.arange(force.size) / rate_hz, force, windows)
