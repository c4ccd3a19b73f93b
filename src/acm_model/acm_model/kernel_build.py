"""Ahead-of-time build of a package's kernels (numba ``pycc``), shared by every package.

A package's build module sets ``ACM_KERNELS=jit`` before importing its kernels,
then calls :func:`main` with its :class:`~acm_model.kernels.KernelSet` and an
``exercise()`` that calls every entry once with exactly the types its cores use.
Each entry is then compiled with that one signature (arrays for any layout, so a
strided view is accepted as under the JIT) into the set's extension module, next
to the sources, and the source hash is written beside it. Nothing is written when
the build fails: the cores then use the JIT.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from acm_model.kernels import KernelSet

__all__ = ['build', 'main', 'signatures']


def _any_layout(ty):
    from numba.core import types

    if isinstance(ty, types.Array):
        return ty.copy(layout='A', readonly=False)
    return ty


def signatures(kernels: KernelSet, exercise: Callable[[], None]) -> dict[str, Any]:
    """Each entry's single compiled signature (layout-free), after ``exercise()``."""
    from numba.core import typing

    if kernels.ahead_of_time or kernels.mode != 'jit':
        raise SystemExit('build_kernels: the kernels were imported before ACM_KERNELS=jit was set')
    exercise()
    out = {}
    for name, dispatcher in sorted(kernels.entries.items()):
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


def build(kernels: KernelSet, exercise: Callable[[], None], force: bool = False) -> bool:
    """Build the set's module unless it matches the sources; return whether it was built."""
    want = kernels.source_hash()
    if not force and kernels.built_hash() == want:
        return False
    from numba.pycc import CC

    sigs = signatures(kernels, exercise)
    stem = kernels.aot_module.rsplit('.', 1)[1]
    with tempfile.TemporaryDirectory(prefix='acm-kernels-') as tmp:
        cc = CC(stem)
        cc.output_dir = tmp
        cc.verbose = False
        for name, sig in sigs.items():
            cc.export(name, sig)(_wrapper(name, kernels.entries[name], len(sig.args)))
        cc.compile()
        built = list(Path(tmp).glob(f'{stem}*'))
        if len(built) != 1:
            raise SystemExit(f'build_kernels: pycc wrote {[p.name for p in built]}')
        for old in kernels.folder.glob(f'{stem}.*'):
            if old != kernels.hash_file:
                old.unlink()
        shutil.move(built[0], kernels.folder / built[0].name)
    kernels.hash_file.write_text(want + '\n')
    return True


def main(
    kernels: KernelSet,
    exercise: Callable[[], None],
    argv: list[str] | None = None,
    *,
    prog: str,
    description: str,
) -> int:
    """``python -m <package's build module> [--force] [--check]``."""
    ap = argparse.ArgumentParser(prog=prog, description=description)
    ap.add_argument('--force', action='store_true', help='build even when current')
    ap.add_argument('--check', action='store_true', help='only check that the build is current')
    a = ap.parse_args(argv)
    label = f'ahead-of-time kernels of {kernels.what}'
    if a.check:
        ok = kernels.built_hash() == kernels.source_hash()
        print(f'{label}: ' + ('current' if ok else 'missing or stale'))
        return 0 if ok else 1
    built = build(kernels, exercise, force=a.force)
    print(f'{label}: ' + ('built' if built else 'current'))
    return 0
