"""Ahead-of-time build of the simulators' kernels (``python -m acm_plant_sim.core.build_kernels``).

Runs the cores once under numba's JIT to learn each entry's argument types
(a short engine run through a fault window, a mount block with each chassis,
the Python-side helpers), then compiles every entry of
:data:`acm_plant_sim.core.kernels.ENTRIES` with exactly those types into the
extension module ``acm_plant_sim.core._aot_kernels`` with numba's ``pycc``,
next to the sources, and writes the source hash beside it. Arrays are
compiled for any layout, so a strided view is accepted as under the JIT.

``tools/setup.sh`` runs it when the hash differs (about a minute); nothing is
written when the build fails, and the simulators then use the JIT.

Usage: ``python -m acm_plant_sim.core.build_kernels [--force] [--check]``
(``--check``: exit 1 when the built module does not match the sources).
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Any

os.environ['ACM_KERNELS'] = 'jit'  # before any kernel module is imported

import numpy as np

from acm_plant_sim.core import kernels

if kernels.MODE != 'jit':
    raise SystemExit('build_kernels: the kernels were imported before ACM_KERNELS=jit was set')

from acm_model.params import load_actuator_params, load_mount_params
from acm_plant_sim.core import crank_sensors, engine, mount_plant, scenario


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


def _any_layout(ty):
    from numba.core import types

    if isinstance(ty, types.Array):
        return ty.copy(layout='A', readonly=False)
    return ty


def signatures() -> dict[str, Any]:
    """Each entry's single compiled signature (layout-free), after :func:`exercise`."""
    from numba.core import typing

    exercise()
    out = {}
    for name, dispatcher in sorted(kernels.ENTRIES.items()):
        sigs = dispatcher.nopython_signatures
        if len(sigs) != 1:
            raise SystemExit(
                f'build_kernels: entry {name} was compiled for {len(sigs)} '
                'signatures; exercise() must call it exactly with the types used'
            )
        sig = sigs[0]
        out[name] = typing.signature(sig.return_type, *(_any_layout(a) for a in sig.args))
    return out


def _wrapper(name: str, dispatcher, nargs: int):
    """A function that calls the dispatcher (keeps its numba options, e.g. error_model)."""
    args = ', '.join(f'a{k}' for k in range(nargs))
    ns = {'_kernel': dispatcher}
    exec(f'def {name}({args}):\n    return _kernel({args})\n', ns)
    return ns[name]


def build(force: bool = False) -> bool:
    """Build the module unless it matches the sources; return whether it was built."""
    want = kernels.source_hash()
    try:
        if not force and kernels.HASH_FILE.read_text().strip() == want:
            return False
    except OSError:
        pass
    from numba.pycc import CC

    sigs = signatures()
    out_dir = kernels.HASH_FILE.parent
    with tempfile.TemporaryDirectory(prefix='acm-kernels-') as tmp:
        cc = CC('_aot_kernels')
        cc.output_dir = tmp
        cc.verbose = False
        for name, sig in sigs.items():
            cc.export(name, sig)(_wrapper(name, kernels.ENTRIES[name], len(sig.args)))
        cc.compile()
        built = list(Path(tmp).glob('_aot_kernels*'))
        if len(built) != 1:
            raise SystemExit(f'build_kernels: pycc wrote {[p.name for p in built]}')
        for old in out_dir.glob('_aot_kernels*'):
            old.unlink()
        target = out_dir / built[0].name
        shutil.move(built[0], target)
    kernels.HASH_FILE.write_text(want + '\n')
    return True


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='build_kernels', description=__doc__.splitlines()[0])
    ap.add_argument('--force', action='store_true', help='build even when current')
    ap.add_argument('--check', action='store_true', help='only check that the build is current')
    a = ap.parse_args(argv)
    if a.check:
        try:
            ok = kernels.HASH_FILE.read_text().strip() == kernels.source_hash()
        except OSError:
            ok = False
        print('ahead-of-time kernels: ' + ('current' if ok else 'missing or stale'))
        return 0 if ok else 1
    built = build(force=a.force)
    print('ahead-of-time kernels: ' + ('built' if built else 'current'))
    return 0


if __name__ == '__main__':
    sys.exit(main())
