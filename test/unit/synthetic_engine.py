"""Synthetic 60-2 crank and cam edges from a known crank speed (test helper).

Written for the estimator tests, independent of ``acm_plant_sim``: the crank
speed is given as a function of the unwrapped cycle angle ``w(theta)``, the
time is integrated as ``t(theta) = integral dtheta / w`` on a fine angle grid,
and the edges are the times at which the crank passes the (error-carrying)
tooth angles, plus Gaussian jitter, floored to the sensor timer.

Conventions as in the estimator: cycle angle 0 at cylinder-1 TDC of firing,
tooth ``j`` edge at revolution angle ``tooth0 + 6 j + error_j`` (j = 0..57),
the cam edge at cycle angle 630 deg.
"""

from __future__ import annotations

import importlib.util
import math
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

# Until the workspace is rebuilt with the new acm_estimator sources (colcon build
# --symlink-install), let the estimator tests import the package from src/.
if importlib.util.find_spec('acm_estimator') is None:  # pragma: no cover
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / 'src' / 'acm_estimator'))

TWO_PI = 2.0 * math.pi
FOUR_PI = 4.0 * math.pi
RPM = TWO_PI / 60.0


@dataclass(frozen=True)
class Wheel:
    teeth_per_rev: int = 60
    missing_teeth: int = 2
    tooth0_deg: float = 270.0
    cam_deg: float = 630.0


def tooth_errors(seed: int = 1, std_deg: float = 0.05, n: int = 58) -> np.ndarray:
    """Fixed per-tooth angle errors [rad] (not forced to zero mean)."""
    return np.radians(np.random.default_rng(seed).normal(0.0, std_deg, n))


def rough_wheel(seed: int, std_deg: float, runout_deg: float) -> np.ndarray:
    """Per-tooth edge errors [rad] of a 60-2 wheel: Gaussian pitch errors plus a
    once-per-revolution run-out of amplitude ``runout_deg`` at a random phase."""
    rng = np.random.default_rng(seed)
    psi = math.radians(270.0) + (TWO_PI / 60) * np.arange(58)
    err = rng.normal(0.0, math.radians(std_deg), 58)
    return err + math.radians(runout_deg) * np.sin(psi + rng.uniform(0.0, TWO_PI))


class SyntheticEngine:
    """Crank angle versus time on a fine grid, and the sensor edges it produces."""

    def __init__(self, theta: np.ndarray, t_s: np.ndarray, w: np.ndarray) -> None:
        self.theta, self.t_s, self.w = theta, t_s, w

    @classmethod
    def from_speed(
        cls,
        w_of_theta: Callable[[np.ndarray], np.ndarray],
        *,
        theta_start: float,
        theta_end: float,
        t_start_s: float = 1.0,
        step_deg: float = 0.1,
    ) -> SyntheticEngine:
        n = math.ceil((theta_end - theta_start) / math.radians(step_deg)) + 1
        th = np.linspace(theta_start, theta_end, n)
        w = np.asarray(w_of_theta(th), dtype=float)
        f = 1.0 / w
        dt = 0.5 * (f[1:] + f[:-1]) * np.diff(th)
        t = t_start_s + np.concatenate([[0.0], np.cumsum(dt)])
        return cls(th, t, w)

    @property
    def t_end_s(self) -> float:
        return float(self.t_s[-1])

    def angle_at(self, t_s: np.ndarray) -> np.ndarray:
        """Unwrapped true cycle angle at times [s] (cubic-accurate via speed)."""
        t_s = np.asarray(t_s, dtype=float)
        i = np.clip(np.searchsorted(self.t_s, t_s) - 1, 0, self.t_s.size - 2)
        dt = t_s - self.t_s[i]
        return (
            self.theta[i]
            + self.w[i] * dt
            + 0.5 * (self.w[i + 1] - self.w[i]) / (self.t_s[i + 1] - self.t_s[i]) * dt * dt
        )

    def speed_at(self, t_s: np.ndarray) -> np.ndarray:
        return np.interp(t_s, self.t_s, self.w)

    def time_at(self, theta: np.ndarray) -> np.ndarray:
        """Time [s] at unwrapped angles (quadratic in the grid step: exact enough)."""
        theta = np.asarray(theta, dtype=float)
        i = np.clip(np.searchsorted(self.theta, theta) - 1, 0, self.theta.size - 2)
        h = theta - self.theta[i]
        f0 = 1.0 / self.w[i]
        f1 = 1.0 / self.w[i + 1]
        step = self.theta[i + 1] - self.theta[i]
        return self.t_s[i] + f0 * h + 0.5 * (f1 - f0) / step * h * h

    def edges(
        self,
        *,
        wheel: Wheel = Wheel(),
        errors_rad: np.ndarray | None = None,
        timer_ns: int = 1000,
        jitter_s: float = 0.5e-6,
        seed: int = 0,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """CAS edge times [ns], their true unwrapped angles [rad], CAM edge times [ns]."""
        n = wheel.teeth_per_rev - wheel.missing_teeth
        pitch = TWO_PI / wheel.teeth_per_rev
        err = np.zeros(n) if errors_rad is None else np.asarray(errors_rad, dtype=float)
        psi = math.radians(wheel.tooth0_deg) + np.arange(n) * pitch + err
        th0, th1 = self.theta[0], self.theta[-1]
        revs = np.arange(math.floor(th0 / TWO_PI) - 1, math.ceil(th1 / TWO_PI) + 1)
        ang = (revs[:, None] * TWO_PI + psi[None, :]).ravel()
        ang = np.sort(ang[(ang >= th0) & (ang <= th1)])
        cams = np.arange(math.floor(th0 / FOUR_PI) - 1, math.ceil(th1 / FOUR_PI) + 1) * FOUR_PI
        cams = cams + math.radians(wheel.cam_deg)
        cams = cams[(cams >= th0) & (cams <= th1)]
        rng = np.random.default_rng(seed)
        t = self.time_at(ang) + rng.normal(0.0, jitter_s, ang.size)
        tc = self.time_at(cams) + rng.normal(0.0, jitter_s, cams.size)
        q = max(int(timer_ns), 1)
        cas = (np.floor(t * 1e9 / q) * q).astype(np.int64)
        cam = (np.floor(tc * 1e9 / q) * q).astype(np.int64)
        return cas, ang, cam


def blocks(
    cas: np.ndarray, cam: np.ndarray, *, t_start_ns: int, t_end_ns: int, block_ns: int = 10_000_000
) -> Iterator[tuple[np.ndarray, np.ndarray, int, int]]:
    """Cut edges into blocks ``(cas, cam, window_start_ns, window_end_ns)``."""
    for ws in range(int(t_start_ns), int(t_end_ns), int(block_ns)):
        we = min(ws + int(block_ns), int(t_end_ns))
        yield (
            cas[np.searchsorted(cas, ws) : np.searchsorted(cas, we)],
            cam[np.searchsorted(cam, ws) : np.searchsorted(cam, we)],
            ws,
            we,
        )


# ----------------------------------------------------------------------------- speed profiles
def firing_speed(
    rpm: float | Callable[[np.ndarray], np.ndarray], harmonics: dict[float, tuple[float, float]]
) -> Callable[[np.ndarray], np.ndarray]:
    """``w(theta) = W(theta) + sum_k A_k cos(k theta + phi_k)`` [rad/s].

    ``rpm`` is a constant or a function of the angle giving the mean speed in
    rad/s; ``harmonics`` maps order k to (A_k [rad/s], phi_k [rad]).
    """

    def w(theta: np.ndarray) -> np.ndarray:
        base = rpm(theta) if callable(rpm) else np.full(theta.shape, rpm * RPM)
        out = base.copy()
        for k, (a, ph) in harmonics.items():
            out += a * np.cos(k * theta + ph)
        return out

    return w


def runup_mean_speed(
    rpm0: float, rpm1: float, duration_s: float, theta_start: float
) -> Callable[[np.ndarray], np.ndarray]:
    """Mean speed of a constant-acceleration run-up, as a function of angle [rad/s]."""
    w0, w1 = rpm0 * RPM, rpm1 * RPM
    alpha = (w1 - w0) / duration_s

    def wm(theta: np.ndarray) -> np.ndarray:
        return np.sqrt(w0 * w0 + 2.0 * alpha * np.clip(theta - theta_start, 0.0, None))

    return wm


def piston_inertia(
    theta: np.ndarray,
    *,
    stroke_m: float = 0.086,
    conrod_m: float = 0.1435,
    rec_mass_kg: float = 0.6,
    j0_kg_m2: float = 0.2,
) -> np.ndarray:
    """J(theta) of an inline 4 from the piston positions, by numerical differentiation."""
    r, ln = stroke_m / 2.0, conrod_m
    h = 1e-5

    def pos(phi: np.ndarray) -> np.ndarray:
        return r * np.cos(phi) + np.sqrt(ln * ln - (r * np.sin(phi)) ** 2)

    total = np.zeros_like(theta)
    for throw in (0.0, math.pi, math.pi, 0.0):
        phi = theta - throw
        v = (pos(phi + h) - pos(phi - h)) / (2.0 * h)
        total += v * v
    return j0_kg_m2 + rec_mass_kg * total


def coast_speed(
    *,
    rpm_start: float,
    theta_start: float,
    friction_nm: float,
    compression: dict[float, tuple[float, float]],
    geometry: dict[str, float] | None = None,
) -> Callable[[np.ndarray], np.ndarray]:
    """Fuel-cut coast-down: ``(1/2) J(theta) w^2 = E0 - T_f (theta - theta0) + dE(theta)``.

    ``compression`` maps order k to (torque amplitude [N m], phase [rad]) of the
    motoring torque ``T sin(k theta + ph)``, whose energy is ``-T/k cos(k theta + ph)``.
    """
    geo = geometry or {}
    w0 = rpm_start * RPM
    j_start = float(piston_inertia(np.array([theta_start]), **geo)[0])
    e0 = 0.5 * j_start * w0 * w0

    def w(theta: np.ndarray) -> np.ndarray:
        de = np.zeros_like(theta)
        de0 = 0.0
        for k, (tq, ph) in compression.items():
            de += -tq / k * np.cos(k * theta + ph)
            de0 += -tq / k * math.cos(k * theta_start + ph)
        e = e0 - friction_nm * (theta - theta_start) + de - de0
        return np.sqrt(2.0 * np.clip(e, 1.0, None) / piston_inertia(theta, **geo))

    return w


def run_through(
    estimator,
    cas,
    cam,
    *,
    t_start_ns: int,
    t_end_ns: int,
    block_ns: int = 10_000_000,
    fuel_cut: bool = False,
    load: float = math.nan,
):
    """Feed an estimator block by block; returns all results and per-block compute times."""
    import time

    results, dts = [], []
    for a, b, ws, we in blocks(
        cas, cam, t_start_ns=t_start_ns, t_end_ns=t_end_ns, block_ns=block_ns
    ):
        t0 = time.perf_counter()
        results += estimator.process_block(a, b, ws, we, load=load, fuel_cut=fuel_cut)
        dts.append(time.perf_counter() - t0)
    return results, np.array(dts)


def coast_down_engine() -> SyntheticEngine:
    """Fuel-cut coast-down 4200 -> 1400 rev/min (about 5 s, 230 revolutions) with a
    motoring torque of 60 N m at order 2 and 15 N m at order 4."""
    th0 = 0.5
    w = coast_speed(
        rpm_start=4200,
        theta_start=th0,
        friction_nm=12.0,
        compression={2.0: (60.0, 0.3), 4.0: (15.0, -0.5)},
    )
    th = np.linspace(th0, th0 + 400 * TWO_PI, 100_000)
    th_end = th[np.argmax(w(th) < 1400 * RPM)]
    return SyntheticEngine.from_speed(w, theta_start=th0, theta_end=th_end)


def standard_coast_down(seed: int = 3, errors_seed: int = 1):
    """The :func:`coast_down_engine` with the tooth errors of ``tooth_errors(errors_seed)``;
    returns (engine, cas, cam, true zero-mean errors)."""
    eng = coast_down_engine()
    err = tooth_errors(errors_seed)
    cas, _, cam = eng.edges(errors_rad=err, seed=seed)
    return eng, cas, cam, err - err.mean()
