"""The controller's numeric kernels: ahead of time, or by numba's JIT.

The controller's per-block numerics on a few hundred samples (the runner
observer's flux integration and gap fit, the harmonic sums of the force and
runner plans, the flux drive's hand-over search and voltage-limited tracking)
are plain Python functions written for numba: as numpy expressions they cost a
microsecond or more per operation on such small arrays, about 1 ms a block in
all, and a flux-drive design 1-7 ms. They are decorated here
(:class:`acm_model.kernels.KernelSet`):

* :func:`kernel` marks a function that only other kernels call;
* :func:`entry` marks a kernel that Python code calls.

``tools/setup.sh`` compiles every entry ahead of time into the extension module
``acm_controller.core._aot_kernels`` (:mod:`acm_controller.build_kernels`), so
the controller loads neither numba nor LLVM. ``ACM_KERNELS`` chooses ``auto``,
``jit`` or ``aot`` (see :mod:`acm_model.kernels`).
"""

from __future__ import annotations

from acm_model.kernels import MODE, KernelSet

__all__ = ['ENTRIES', 'KERNELS', 'MODE', 'SOURCES', 'entry', 'kernel', 'status']

#: Modules whose text the compiled kernels depend on.
SOURCES = (
    'acm_controller.core.kernels',
    'acm_controller.build_kernels',
    'acm_controller.core.numeric_kernels',
)

KERNELS = KernelSet('acm_controller.core._aot_kernels', SOURCES, what='the controller')
#: JIT dispatchers of the entries by exported name (filled in JIT mode only).
ENTRIES = KERNELS.entries
kernel = KERNELS.kernel
entry = KERNELS.entry
status = KERNELS.status
