"""The graph's time source as a node's loop: engine_sim's and exciter_sim's.

A time-source node publishes each block's inputs (:meth:`publish_block`), its
``BlockDone`` and ``/clock``, then waits for the participants of the block protocol
(:class:`acm_graph.time_source.TimeSource`) one block behind (``lead_blocks``); with
``real_time: true`` it paces the same blocks to the wall clock instead. The node gives:

* ``tcfg`` (:class:`TimeSourceSettings`), ``block_ns``, ``time_ns`` (sim time so far),
  ``end_ns`` (where to stop, None: until interrupted),
  ``sequence`` (blocks published), ``late_blocks`` and ``last_late`` (counters);
* ``sync`` (:class:`acm_graph.sim_sync.BlockSync`) and ``source`` (its ``TimeSource``);
* ``publish_block(offset_ns) -> end_ns``, ``publish_clock(t_ns)``,
  ``publish_diagnostics(t_ns)`` and ``describe()`` (what it runs, for the log).
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass

from acm_graph.node_main import spin_once as _spin_once
from acm_graph.node_main import stop_requested
from acm_model.errors import ParameterError
from acm_model.settings import setting
from acm_plant_sim.core import kernels

__all__ = ['TimeSourceSettings', 'run_time_source']


@dataclass(frozen=True)
class TimeSourceSettings:
    """How engine_sim drives time (beside the engine's own :class:`EngineSettings`)."""

    block_s: float = setting(
        0.01,
        unit='s',
        low=0.001,
        high=0.1,
        description='block length: the time advanced per step of the graph',
    )
    duration_s: float = setting(
        0.0,
        unit='s',
        low=0.0,
        high=1.0e6,
        description='simulated time to run, then stop (0: run until interrupted; exciter_sim: '
        'its program, cut here if this is shorter)',
    )
    real_time: bool = setting(
        False, unit='', description='pace blocks to the wall clock instead of sim time'
    )
    rate_factor: float = setting(
        1.0,
        unit='1',
        low=0.01,
        high=100.0,
        description='in real_time mode, sim seconds per wall second',
    )
    participants: tuple = setting(
        ('auto',),
        unit='',
        description='node names the sim-time source waits for each block; '
        "['auto']: every node of the block protocol found within 5 s of the start (and on "
        "while more appear); ['']: nobody",
    )
    block_timeout_s: float = setting(
        2.0,
        unit='s',
        low=0.01,
        high=60.0,
        description='wall-clock wait for the participants of a block before going on',
    )
    startup_timeout_s: float = setting(
        30.0,
        unit='s',
        low=0.0,
        high=600.0,
        description='wall-clock wait for every participant to appear before the first block',
    )
    settle_s: float = setting(
        0.5,
        unit='s',
        low=0.0,
        high=10.0,
        description='extra wall-clock wait after all participants appeared (DDS matching)',
    )
    lead_blocks: int = setting(
        1,
        unit='1',
        low=0,
        high=1,
        description='blocks the time source runs ahead of its slowest participant: 1 lets '
        'the engine and the estimator compute the next block while the mount and the '
        'controller finish this one (their inputs still gate each block: the same results); '
        '0 waits for every block before the next',
    )
    drop_after_misses: int = setting(
        3,
        unit='1',
        low=1,
        high=1000,
        description='consecutive misses after which a participant is no longer waited for',
    )
    exit_when_done: bool = setting(
        True, unit='', description='exit (code 0) when duration_s has been simulated'
    )
    diagnostics_period_blocks: int = setting(
        10, unit='1', low=1, high=10000, description='publish /diagnostics every this many blocks'
    )

    def validate(self) -> None:
        ns = self.block_s * 1e9
        if abs(ns - round(ns)) > 1e-3:
            raise ParameterError(f'block_s = {self.block_s!r} is not a whole number of ns')


def _run(node, executor) -> None:
    cfg = node.tcfg
    end_ns = node.end_ns

    def spin_once(timeout_s: float) -> None:
        _spin_once(executor, timeout_s)

    if cfg.real_time:
        offset = (node.get_clock().now().nanoseconds // node.block_ns) * node.block_ns
        wall0 = time.monotonic()
        while not stop_requested() and (end_ns is None or node.time_ns < end_ns):
            t_end = node.publish_block(offset)
            node.sync.done(t_end)
            due = wall0 + (t_end - offset) * 1e-9 / cfg.rate_factor
            while not stop_requested() and time.monotonic() < due:
                spin_once(max(0.0, min(0.005, due - time.monotonic())))
            if node.sequence % cfg.diagnostics_period_blocks == 0:
                node.publish_diagnostics(t_end)
        return

    node.publish_clock(0)
    missing = node.source.wait_startup(
        spin_once, timeout_s=cfg.startup_timeout_s, settle_s=cfg.settle_s
    )
    if missing:
        node.get_logger().warn(
            f'starting without participants {missing}: no hello within {cfg.startup_timeout_s:g} s'
        )
    node.get_logger().info(
        f'{node.get_name()}: {node.describe()}, blocks of {cfg.block_s * 1e3:g} ms, '
        f'waiting for {list(node.source.participants) or "nobody"}; {kernels.status()}'
    )

    def wait_for(t_wait: int) -> None:
        late = node.source.wait_block(t_wait, spin_once)
        if late:
            node.late_blocks += 1
            node.last_late = late
            node.get_logger().warn(
                f'block ending {t_wait * 1e-9:.3f} s: no answer from {late}',
                throttle_duration_sec=2.0,
            )

    wall0 = time.monotonic()
    cpu0 = time.process_time()
    ahead: deque[int] = deque()  # blocks published and not yet answered by everybody
    while not stop_requested() and (end_ns is None or node.time_ns < end_ns):
        t_end = node.publish_block(0)
        node.sync.done(t_end)
        node.publish_clock(t_end)
        ahead.append(t_end)
        if len(ahead) > cfg.lead_blocks:
            wait_for(ahead.popleft())
        if node.sequence % cfg.diagnostics_period_blocks == 0:
            node.publish_diagnostics(t_end)
    while ahead and not stop_requested():
        wait_for(ahead.popleft())
    wall = time.monotonic() - wall0
    cpu = time.process_time() - cpu0
    node.publish_diagnostics(node.time_ns)
    node.get_logger().info(
        f'{node.get_name()}: simulated {node.time_ns * 1e-9:.3f} s in {wall:.3f} s wall '
        f'({node.time_ns * 1e-9 / max(wall, 1e-9):.2f}x real time), '
        f'{node.source.deadline_misses} deadline misses, {cpu:.3f} s CPU'
    )


def run_time_source(node, executor) -> None:
    """The time source's loop (``run_node``'s ``run``): blocks until the end, then linger
    unless ``exit_when_done``."""
    _run(node, executor)
    if not node.tcfg.exit_when_done:
        while not stop_requested():
            executor.spin_once(timeout_sec=0.1)
