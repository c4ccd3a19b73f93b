"""``acm-bench``: measure the ACM (a benchmark, not a test).

The dispatcher of the ``acm-bench`` console script: it builds the top parser, each command
module of :mod:`acm_tools.bench` registers its sub-parser (``add_parser``) and runs the
command (``run``, its exit code).

``acm-bench plant`` runs engine_sim + mount_sim as separate processes on the
sim-time block protocol and prints the sim-time / wall-time ratio, CPU time
and peak resident memory of each node, as a Markdown table, and writes JSON
(:mod:`acm_tools.bench.plant`). ``acm-bench profile`` runs the full graph with every node
under cProfile and splits each node's CPU per block into kinds of work
(:mod:`acm_tools.bench.profile`). ``acm-bench core`` times the controller's core per
call in the batch loop, on 13.5 and 12 V (:mod:`acm_tools.bench.core`).

``acm-bench control`` sweeps the drives (flux, the default, and the current
drives shaped, naive and bias, and the FxLMS peer) over the operating points
(idle in D, steady 1500 and 3000 rev/min, the 800-3000 rev/min run-up, idle
with the plant's mount parameters 10 % off the controller's model either way,
idle on a 12 V supply) with the batch form of the graph
(:mod:`acm_tools.loop`), and prints the firing-order and RMS reduction of the
chassis force, and the estimator's error; then a 60 s steady idle per drive
(flux, shaped, FxLMS): the reduction per 1 s frame, median and worst
(:mod:`acm_tools.bench.control`).

``acm-bench hardware``: a seeded population of real hardware units (coil, amplifier, sensor,
rubber and fluid tolerances) at -20, 23 and 80 degC, at idle for the flux drive, the shaped
current drive and the FxLMS peer; ``--effects``: each effect's own cost on one unit
(:mod:`acm_tools.bench.hardware`).

``acm-bench stiffness``: the paper's Fig. 17 test, dynamic stiffness |F_y|/X off vs on (0.1 mm,
20-100 Hz, exciter as reference; :mod:`acm_tools.bench.stiffness`). ``acm-bench thd``: the
actuator force THD of each current mode at 25, 50 and 100 Hz in the same test
(:mod:`acm_tools.bench.thd`).

``acm-bench pullin``: whether the controller keeps the runner off the pole faces far beyond
its force cap (low speed, high load, tip-ins): the flux drive (the default), and the shaped
current drive with its runner sensing and with the fixed limit that preceded it
(:mod:`acm_tools.bench.pullin`).

``acm-bench orders``: the firing and the 4th order cancelled together at idle over a minute,
the flux drive against the firing order alone and the FxLMS peer, each against the same
window of a run with the ACM off (:mod:`acm_tools.bench.orders`).

``acm-bench estimator``: the estimator against the load-cell truth (issue #4: accuracy against
averaging time with and without the learned tooth table, run-up tracking, lock, compute time
per block; :mod:`acm_tools.bench.estimator`).

``acm-bench memory``: RSS of each node over a 10-minute closed-loop run of the full graph, and
whether it stays flat (issue #7; :mod:`acm_tools.bench.memory`).

``acm-bench realtime``: a vehicle bag at 1x wall time through mount_sim, the estimator and the
controller in wall-clock mode, without the block protocol; latency and late commands
(:mod:`acm_tools.bench.realtime`).

``acm-bench messages``: what one message of each of the graph's types costs a publishing and
a taking process here, and so what the graph's messages alone need a block
(:mod:`acm_tools.bench.messages`).

``acm-bench latency`` (CAS block to coil command, from a bag), ``acm-bench summary`` (all
results of a folder against the goals) and ``acm-bench readme`` (the headline table into
README.md): :mod:`acm_tools.bench.latency`, :mod:`acm_tools.bench.summary`,
:mod:`acm_tools.bench.readme`.
"""

from __future__ import annotations

import argparse

from acm_tools.bench import (
    control,
    core,
    estimator,
    hardware,
    latency,
    memory,
    messages,
    orders,
    plant,
    profile,
    pullin,
    readme,
    realtime,
    stiffness,
    summary,
    thd,
)

__all__ = ['COMMANDS', 'build_parser', 'main']

COMMANDS = (
    plant,
    profile,
    core,
    control,
    hardware,
    pullin,
    orders,
    latency,
    realtime,
    messages,
    stiffness,
    thd,
    summary,
    readme,
    estimator,
    memory,
)
"""The command modules, in the order ``acm-bench --help`` lists them. Each has
``add_parser(subparsers)`` (which sets ``run`` as the sub-parser's default) and
``run(args) -> int``; their imports are light, the heavy ones happen in ``run``."""


def build_parser() -> argparse.ArgumentParser:
    """The ``acm-bench`` parser with the sub-parser of every command of :data:`COMMANDS`."""
    p = argparse.ArgumentParser(prog='acm-bench', description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest='cmd', required=True)
    for command in COMMANDS:
        command.add_parser(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``acm-bench`` console script: parse ``argv``, run the command."""
    args = build_parser().parse_args(argv)
    return args.run(args)
