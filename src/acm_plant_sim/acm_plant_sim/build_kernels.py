"""Ahead-of-time build of the simulators' kernels (``python -m acm_plant_sim.build_kernels``).

Runs the cores once under numba's JIT to learn each entry's argument types
(a short engine run through a fault window, a mount block with each chassis, ideal
and of a drawn unit,
the Python-side helpers), then compiles every entry of
:data:`acm_plant_sim.core.kernels.ENTRIES` with exactly those types into the
extension module ``acm_plant_sim.core._aot_kernels`` with numba's ``pycc``,
next to the sources, and writes the source hash beside it. Arrays are
compiled for any layout, so a strided view is accepted as under the JIT.

``tools/setup.sh`` runs it when the hash differs (about a minute); nothing is
written when the build fails, and the simulators then use the JIT.

Usage: ``python -m acm_plant_sim.build_kernels [--force] [--check]``
(``--check``: exit 1 when the built module does not match the sources).
"""

from __future__ import annotations

import os
import sys

os.environ['ACM_KERNELS'] = 'jit'  # before any kernel module is imported

import numpy as np

from acm_model import kernel_build
from acm_model.params import load_actuator_params, load_mount_params
from acm_plant_sim.core import crank_sensors, engine, hardware, kernels, mount_plant, scenario


def exercise() -> None:
    """Call every entry at least once with the types the simulators use."""
    settings = engine.EngineSettings(scenario='idle_d', seed=3)
    sim = engine.EngineSimulator(settings)
    sim.advance(20_000_000)
    s = scenario.build_scenario(settings)
    s.target_speed_rpm(0.5)
    s.fuel_cut_at(0.5)
    crank_sensors.hermite_value(0.0, 1.0, 1.0, 1.0, 1.0, 0.5)
    crank_sensors.hermite_crossing(0.0, 1.0, 1.0, 1.0, 1.0, 0.5)
    mp, ap = load_mount_params(), load_actuator_params()
    for chassis in ('fixed', 'mass_spring'):
        plant = mount_plant.MountPlant(mount_plant.MountSettings(chassis=chassis), mp, ap)
        plant.advance(0, 1_000_000, x_start_ns=0, x_rate_hz=20000.0, x_m=np.zeros(20))
        # A real unit (every effect on): the unit's block.
        unit = hardware.draw_unit(0)
        settings = mount_plant.MountSettings(chassis=chassis)
        plant = mount_plant.MountPlant(settings, mp, ap, unit=unit)
        plant.advance(0, 1_000_000, x_start_ns=0, x_rate_hz=20000.0, x_m=np.zeros(20))
    # The command lookup, of a current window and of a flux window.
    sched = plant.schedule
    for flux in ((), (0.01,) * 4):
        sched.offer(
            start_ns=0, rate_hz=sched.rate_hz, current_1_a=(1.0,) * 4, current_2_a=(1.0,) * 4,
            voltage_ff_1_v=(), voltage_ff_2_v=(), enable=True, flux_1_wb=flux, flux_2_wb=flux,
        )  # fmt: skip
        sched.sample(np.arange(0, 200_000, 50_000, dtype=np.int64))


def main(argv: list[str] | None = None) -> int:
    return kernel_build.main(
        kernels.KERNELS, exercise, argv, prog='build_kernels', description=__doc__.splitlines()[0]
    )


if __name__ == '__main__':
    sys.exit(main())
