"""How the simulators' numeric kernels are compiled: ahead of time, or by numba's JIT.

The inner loops of the simulators (the engine's RK4 integration with the
crank sensors, the mount plant's 200 kHz block) are plain Python functions
written for numba and decorated here:

* :func:`kernel` marks a function that only other kernels call;
* :func:`entry` marks a kernel that Python code calls.

``tools/setup.sh`` compiles every entry ahead of time into the extension
module ``acm_plant_sim.core._aot_kernels`` (numba's ``pycc``, see
:mod:`acm_plant_sim.core.build_kernels`). A simulator that finds it loads
neither numba nor LLVM: about 110 MB less resident memory per process and no
compile or cache load at start. The module records a hash of the sources it
was built from; when it is missing or was built from other sources (a kernel
edited since the last setup), the kernels are compiled by numba's JIT on
first use, as the same functions, with the same results.

``ACM_KERNELS`` chooses: ``auto`` (default: ahead of time when current, else
JIT), ``jit`` (always JIT; the build uses it), ``aot`` (ahead of time or an
error naming why not).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import os
from pathlib import Path
from typing import Any

__all__ = ['ENTRIES', 'MODE', 'SOURCES', 'entry', 'kernel', 'source_hash', 'status']

_HERE = Path(__file__).resolve().parent

#: Modules whose text the compiled kernels depend on: the kernels, what they call, and the
#: Python code that sets the types of their arguments.
SOURCES = (
    'acm_plant_sim.core.kernels',
    'acm_plant_sim.core.build_kernels',
    'acm_plant_sim.core.crank_sensors',
    'acm_plant_sim.core.engine',
    'acm_plant_sim.core.engine_kernels',
    'acm_plant_sim.core.engine_settings',
    'acm_plant_sim.core.cylinder',
    'acm_plant_sim.core.scenario',
    'acm_plant_sim.core.mount_plant',
    'acm_model.actuator',
    'acm_model.engine',
)

AOT_MODULE = 'acm_plant_sim.core._aot_kernels'
HASH_FILE = _HERE / '_aot_kernels.sha256'

#: JIT dispatchers of the entries by exported name (filled in JIT mode only).
ENTRIES: dict[str, Any] = {}


def _source_path(module: str) -> Path:
    prefix = 'acm_plant_sim.core.'
    if module.startswith(prefix):
        return _HERE / (module[len(prefix) :] + '.py')
    spec = importlib.util.find_spec(module)
    if spec is None or spec.origin is None:
        raise ImportError(f'kernel source module {module} not found')
    return Path(spec.origin)


def source_hash() -> str:
    """SHA-256 over the texts of :data:`SOURCES` (what an ahead-of-time build must match)."""
    h = hashlib.sha256()
    for module in SOURCES:
        h.update(module.encode())
        h.update(_source_path(module).read_bytes())
    return h.hexdigest()


def _load_aot(mode: str):
    """The ahead-of-time module and why it is not used (None, reason) otherwise."""
    if mode == 'jit':
        return None, 'ACM_KERNELS=jit'
    try:
        built = HASH_FILE.read_text().strip()
    except OSError:
        return None, 'not built (tools/setup.sh builds it)'
    if built != source_hash():
        return None, 'built from other sources (tools/setup.sh rebuilds it)'
    try:
        return importlib.import_module(AOT_MODULE), ''
    except ImportError as exc:
        return None, f'not loadable ({exc})'


# A bad choice ends the process with one line (SystemExit, no traceback): this
# runs when a simulator imports its core, before any node code could catch it.
MODE = os.environ.get('ACM_KERNELS', 'auto').strip().lower() or 'auto'
if MODE not in ('auto', 'jit', 'aot'):
    raise SystemExit(f"error: ACM_KERNELS={MODE!r}: expected 'auto', 'jit' or 'aot'")
_AOT, _WHY_NOT = _load_aot(MODE)
if MODE == 'aot' and _AOT is None:
    raise SystemExit(f'error: ACM_KERNELS=aot but the ahead-of-time kernels are {_WHY_NOT}')


def status() -> str:
    """One line for logs: which kernels this process runs."""
    if _AOT is not None:
        return 'kernels: ahead-of-time (numba pycc)'
    return f'kernels: numba JIT (ahead-of-time module {_WHY_NOT})'


def exported_name(func) -> str:
    """Name of ``func``'s entry in the ahead-of-time module: ``<module>__<function>``."""
    return f'{func.__module__.rsplit(".", 1)[-1]}__{func.__name__}'


def kernel(**options):
    """Decorator of a kernel that only kernels call (numba.njit options, cached)."""
    if _AOT is not None:
        return lambda func: func  # compiled into the entries that call it
    import numba

    return numba.njit(cache=True, **options)


def entry(**options):
    """Decorator of a kernel that Python calls: the ahead-of-time function or a JIT dispatcher."""

    def decorate(func):
        name = exported_name(func)
        if _AOT is not None:
            compiled = getattr(_AOT, name, None)
            if compiled is None:
                raise ImportError(f'{AOT_MODULE} has no kernel {name}: run tools/setup.sh')
            return compiled
        import numba

        dispatcher = numba.njit(cache=True, **options)(func)
        ENTRIES[name] = dispatcher
        return dispatcher

    return decorate
