"""Ahead-of-time build of the controller's kernels (``python -m acm_controller.build_kernels``).

Runs the runner sensing, a harmonic sum, the flux drive's hand-over search and its
voltage-limited tracking once under numba's JIT (a synthetic sense block of a runner
that moves at 25 and 50 Hz between two driven coils, a 25 Hz force), to learn each
entry's argument types, then compiles every entry of
:data:`acm_controller.core.kernels.ENTRIES` with exactly those types into the extension
module ``acm_controller.core._aot_kernels`` (:func:`acm_model.kernel_build.build`).

``tools/setup.sh`` runs it when the hash differs; nothing is written when the
build fails, and the controller then uses the JIT.

Usage: ``python -m acm_controller.build_kernels [--force] [--check]``
(``--check``: exit 1 when the built module does not match the sources).
"""

from __future__ import annotations

import os
import sys

os.environ['ACM_KERNELS'] = 'jit'  # before any kernel module is imported

import numpy as np

from acm_controller.core import kernels
from acm_controller.core.flux_drive import _best_hand_over, track_voltage_limited
from acm_controller.core.force import CrankReference, harmonic_sum
from acm_controller.core.runner_sense import RunnerSensing
from acm_model import kernel_build
from acm_model.params import load_actuator_params


def exercise() -> None:
    """Call every entry at least once with the types the controller uses."""
    act = load_actuator_params()
    sensing = RunnerSensing(act, orders=(0.0, 2.0), learning_s=0.5, margin=1.5, hold_s=0.2)
    crank = CrankReference(stamp_ns=0, angle_rad=0.0, speed_rad_s=2.0 * np.pi * 12.5)
    fs, n = 20000.0, 200
    l0, g0, r = act.coil_inductance_h, act.nominal_gap_m, act.coil_resistance_ohm
    for block in range(3):
        t = (block * n + np.arange(n + 1)) / fs
        x = 3e-5 * np.sin(2 * np.pi * 25.0 * t) + 1e-5 * np.sin(2 * np.pi * 50.0 * t)
        wave = np.sin(2 * np.pi * 25.0 * t)
        i1, i2 = 1.5 + 1.2 * wave, 1.5 - 1.2 * wave
        lam1, lam2 = l0 * g0 * i1 / (g0 - x), l0 * g0 * i2 / (g0 + x)
        v1 = r * 0.5 * (i1[:-1] + i1[1:]) + np.diff(lam1) * fs
        v2 = r * 0.5 * (i2[:-1] + i2[1:]) + np.diff(lam2) * fs
        start = round(block * n * 1e9 / fs)
        sensing.note_window(start, fs, np.zeros(n))
        sensing.on_sense(start, fs, v1, v2, i1[:-1], i2[:-1], active=True, crank=crank)
    harmonic_sum(np.array([2.0, 4.0]), np.array([1.0 + 0.5j, 0.2j]), crank.angle_at(0, n, fs))
    theta = np.linspace(0.0, 2.0 * np.pi, 801)
    _best_hand_over(act, 40.0 * np.cos(theta), 5e-5 * np.cos(theta + 0.5), 1.0 / fs)
    ref = 0.03 + 0.02 * np.sin(theta)
    track_voltage_limited(act, ref, np.full(ref.size, g0), dt_s=1.0 / fs, voltage_limit_v=12.0)


def main(argv: list[str] | None = None) -> int:
    return kernel_build.main(
        kernels.KERNELS, exercise, argv, prog='build_kernels', description=__doc__.splitlines()[0]
    )


if __name__ == '__main__':
    sys.exit(main())
