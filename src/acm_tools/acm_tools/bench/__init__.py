"""``acm-bench``: the ACM's benchmarks, one module per command.

:mod:`acm_tools.bench.cli` builds the command line; each command module (``plant``,
``control``, ``pullin``, ``latency``, ``stiffness``, ``thd``, ``summary``, ``readme``,
``estimator``, ``memory``) registers its sub-parser and runs it; :mod:`acm_tools.bench.common`
holds what they share.
"""

from acm_tools.bench.cli import main

__all__ = ['main']
