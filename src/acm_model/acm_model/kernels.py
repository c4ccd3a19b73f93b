"""Numeric kernels compiled ahead of time, or by numba's JIT: the machinery every package shares.

A package's inner loops (the engine's RK4 integration, the mount plant's
200 kHz block, the controller's runner observer) are plain Python functions
written for numba and decorated by the package's :class:`KernelSet`:

* :meth:`KernelSet.kernel` marks a function that only other kernels call;
* :meth:`KernelSet.entry` marks a kernel that Python code calls.

``tools/setup.sh`` compiles every entry of a set ahead of time into the set's
extension module (numba's ``pycc``, :func:`acm_model.kernel_build.build`). A
process that finds it loads neither numba nor LLVM: about 110 MB less resident
memory and no compile or cache load at start. The module records a hash of the
sources it was built from; when it is missing or was built from other sources
(a kernel edited since the last setup), the kernels are compiled by numba's JIT
on first use, as the same functions, with the same results.

``ACM_KERNELS`` chooses, for every set: ``auto`` (default: ahead of time when
current, else JIT), ``jit`` (always JIT; the build uses it), ``aot`` (ahead of
time or an error naming why not).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = ['MODE', 'KernelSet']

# A bad choice ends the process with one line (SystemExit, no traceback): this runs
# when a core first imports its kernels, before any node code could catch it.
MODE = os.environ.get('ACM_KERNELS', 'auto').strip().lower() or 'auto'
if MODE not in ('auto', 'jit', 'aot'):
    raise SystemExit(f"error: ACM_KERNELS={MODE!r}: expected 'auto', 'jit' or 'aot'")

#: The modules of this machinery: part of every set's sources (a build depends on them).
MACHINERY = ('acm_model.kernels', 'acm_model.kernel_build')


class KernelSet:
    """The kernels of one package and their ahead-of-time module.

    Parameters
    ----------
    aot_module : str
        The extension module the build writes (``acm_plant_sim.core._aot_kernels``);
        it lives in the folder of its package, beside the hash file.
    sources : sequence of str
        Modules whose text the compiled kernels depend on: the kernels, what they
        call, and the Python code that sets the types of their arguments
        (:data:`MACHINERY` is added).
    what : str
        Whose kernels, for the status line ("the simulators'").
    setup_hint : str
        How to build them, for the messages (``tools/setup.sh``).
    """

    def __init__(
        self,
        aot_module: str,
        sources: Sequence[str],
        *,
        what: str,
        setup_hint: str = 'tools/setup.sh',
    ) -> None:
        self.aot_module = aot_module
        self.sources = tuple(sources) + tuple(m for m in MACHINERY if m not in sources)
        self.what = what
        self.setup_hint = setup_hint
        package = aot_module.rsplit('.', 1)[0]
        spec = importlib.util.find_spec(package)
        if spec is None or not spec.submodule_search_locations:
            raise ImportError(f'kernel package {package} not found')
        self.folder = Path(next(iter(spec.submodule_search_locations))).resolve()
        self.hash_file = self.folder / (aot_module.rsplit('.', 1)[1] + '.sha256')
        #: JIT dispatchers of the entries by exported name (filled in JIT mode only).
        self.entries: dict[str, Any] = {}
        self.mode = MODE
        self._aot, self.why_not = self._load_aot()
        if MODE == 'aot' and self._aot is None:
            raise SystemExit(
                f'error: ACM_KERNELS=aot but the ahead-of-time kernels of {what} are '
                f'{self.why_not}'
            )

    @property
    def ahead_of_time(self) -> bool:
        """True when this process runs the ahead-of-time kernels."""
        return self._aot is not None

    def _source_path(self, module: str) -> Path:
        spec = importlib.util.find_spec(module)
        if spec is None or spec.origin is None:
            raise ImportError(f'kernel source module {module} not found')
        return Path(spec.origin)

    def source_hash(self) -> str:
        """SHA-256 over the texts of the sources (what an ahead-of-time build must match)."""
        h = hashlib.sha256()
        for module in self.sources:
            h.update(module.encode())
            h.update(self._source_path(module).read_bytes())
        return h.hexdigest()

    def built_hash(self) -> str | None:
        """The source hash the ahead-of-time module was built from (None: not built)."""
        try:
            return self.hash_file.read_text().strip()
        except OSError:
            return None

    def _load_aot(self):
        """The ahead-of-time module and why it is not used (None, reason) otherwise."""
        if MODE == 'jit':
            return None, 'ACM_KERNELS=jit'
        built = self.built_hash()
        if built is None:
            return None, f'not built ({self.setup_hint} builds it)'
        if built != self.source_hash():
            return None, f'built from other sources ({self.setup_hint} rebuilds it)'
        try:
            return importlib.import_module(self.aot_module), ''
        except ImportError as exc:
            return None, f'not loadable ({exc})'

    def status(self) -> str:
        """One line for logs: which kernels this process runs."""
        if self._aot is not None:
            return 'kernels: ahead-of-time (numba pycc)'
        return f'kernels: numba JIT (ahead-of-time module {self.why_not})'

    @staticmethod
    def exported_name(func) -> str:
        """Name of ``func``'s entry in the ahead-of-time module: ``<module>__<function>``."""
        return f'{func.__module__.rsplit(".", 1)[-1]}__{func.__name__}'

    def kernel(self, **options):
        """Decorator of a kernel that only kernels call (numba.njit options, cached)."""
        if self._aot is not None:
            return lambda func: func  # compiled into the entries that call it
        import numba

        return numba.njit(cache=True, **options)

    def entry(self, **options):
        """Decorator of a kernel that Python calls: the ahead-of-time function or a JIT one."""

        def decorate(func):
            name = self.exported_name(func)
            if self._aot is not None:
                compiled = getattr(self._aot, name, None)
                if compiled is None:
                    raise ImportError(
                        f'{self.aot_module} has no kernel {name}: run {self.setup_hint}'
                    )
                return compiled
            import numba

            dispatcher = numba.njit(cache=True, **options)(func)
            self.entries[name] = dispatcher
            return dispatcher

        return decorate
