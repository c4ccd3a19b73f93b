"""The simulators' numeric kernels: ahead of time, or by numba's JIT.

The inner loops of the simulators (the engine's RK4 integration with the
crank sensors, the mount plant's 200 kHz block, ideal and of a real unit) are
plain Python functions written for numba and decorated here (:class:`acm_model.kernels.KernelSet`):

* :func:`kernel` marks a function that only other kernels call;
* :func:`entry` marks a kernel that Python code calls.

``tools/setup.sh`` compiles every entry ahead of time into the extension
module ``acm_plant_sim.core._aot_kernels`` (:mod:`acm_plant_sim.build_kernels`).
``ACM_KERNELS`` chooses ``auto``, ``jit`` or ``aot`` (see :mod:`acm_model.kernels`).
"""

from __future__ import annotations

from acm_model.kernels import MODE, KernelSet

__all__ = ['ENTRIES', 'KERNELS', 'MODE', 'SOURCES', 'entry', 'kernel', 'status']

#: Modules whose text the compiled kernels depend on: the kernels, what they call, and the
#: Python code that sets the types of their arguments.
SOURCES = (
    'acm_plant_sim.core.kernels',
    'acm_plant_sim.build_kernels',
    'acm_plant_sim.core.crank_sensors',
    'acm_plant_sim.core.engine',
    'acm_plant_sim.core.engine_kernels',
    'acm_plant_sim.core.engine_settings',
    'acm_plant_sim.core.cylinder',
    'acm_plant_sim.core.scenario',
    'acm_plant_sim.core.mount_plant',
    'acm_plant_sim.core.mount_settings',
    'acm_plant_sim.core.hardware_kernel',
    'acm_plant_sim.core.hardware',
    'acm_plant_sim.core.command_schedule',
    'acm_model.actuator',
    'acm_model.engine',
)

KERNELS = KernelSet('acm_plant_sim.core._aot_kernels', SOURCES, what='the simulators')
#: JIT dispatchers of the entries by exported name (filled in JIT mode only).
ENTRIES = KERNELS.entries
kernel = KERNELS.kernel
entry = KERNELS.entry
status = KERNELS.status
