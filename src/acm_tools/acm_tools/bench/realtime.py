"""``acm-bench realtime``: the graph on the wall clock, as on a vehicle, from a vehicle bag.

``replay BAG --wall`` plays a vehicle recording (pulses, engine-side motion, engine state)
at 1x wall time into mount_sim, the estimator and the controller, all three in wall-clock
mode (``sync_blocks:=false``): no block protocol, nobody waits for anybody, the amplifier
uses whatever command it has, as in a car. ``record`` (without ``--sync``: receive-time
stamps on the wall clock) keeps ``/engine/cas``, ``/acm/coil_command`` and ``/diagnostics``,
and the figures come from that recording:

* the latency from a CAS block to the coil command computed from it (median, 99th
  percentile, largest), paired as :func:`acm_tools.bench.latency.latency_stats` pairs them;
* **late commands**: a command that arrived after the amplifier needed it, that is after a
  block running past the newest window it had (the command before's) had arrived, so the
  amplifier held zero current for part of that block; and commands that took longer than
  one block;
* blocks without a command, and each node's CPU time per block during the replay;
* the amplifier's own count: how long mount_sim held no valid command (its fail-safe) after
  it had first followed commands through a whole block (``starved_ms_total`` on
  ``/diagnostics``, recorded too), which does not depend on the recorder's timing.

The recorder's receive time stands for the amplifier's: both subscribe to the same
publisher on this machine. Without ``BAG`` a vehicle bag of the idle in D is recorded first
(sim time, ``--duration`` + 1 s). Writes ``realtime.json`` to ``--out``.

``--fifo N`` runs the three nodes under the real-time policy SCHED_FIFO with priority N, as
on a vehicle computer that gives its control tasks a real-time priority, and the replay and
the recorder at N + 10, above them: the instruments must see the CAS block when it is sent,
not when the nodes leave them a core (with the recorder below the nodes the latency looks
small only because its CAS receive time is late). The nodes then run with one BLAS thread
(:data:`acm_tools.graph_runner.FIFO_ENV`: a BLAS worker waiting at a real-time priority
holds its core). Needs CAP_SYS_NICE (root); writes ``realtime_fifo.json``.
"""

from __future__ import annotations

import argparse
import itertools
import json
import shutil
import time
from pathlib import Path

from acm_tools.bench.common import (
    add_out,
    duration_ok,
    error,
    machine_reference,
    out_folder,
    progress,
)

__all__ = ['add_parser', 'bench_realtime', 'late_commands', 'run']

#: What the run's recorder keeps.
RECORDED = ('/engine/cas', '/acm/harmonic', '/acm/coil_command', '/diagnostics')

#: Table rows of the path's stages.
STAGE_ROWS = {
    'estimator': 'of which CAS block -> estimate',
    'controller': 'of which estimate -> coil command',
}

#: The nodes of the wall-clock run, in start order.
NODES = (
    ('acm_plant_sim', 'mount_sim'),
    ('acm_estimator', 'estimator'),
    ('acm_controller', 'controller'),
)


def late_commands(cas: dict[int, int], commands: list[tuple[int, int, int, int]]) -> dict:
    """Late and missing commands of a wall-clock run.

    Parameters
    ----------
    cas : dict
        CAS blocks: window end [ns, bag time] -> receive time [ns, wall clock].
    commands : list of tuple
        Coil commands ``(stamp [ns, bag time], window start [ns, bag time], window end
        [ns, bag time], receive time [ns, wall clock])``; the stamp is the block end the
        command was computed after.

    Returns
    -------
    dict
        ``late``: commands that came after the amplifier needed them: the window of the
        command before had run out within a block that had already arrived (the CAS
        block of the same window stands for the mount's displacement block, which comes
        from the same source at the same time), so the amplifier held zero current for
        part of it; an empty window (the ACM disabled) runs out never.
        ``over_one_block``: commands received more than one block after their CAS block.
        ``missing``: CAS blocks (after the first command) without a command.
        ``block_ms``: the block length.
    """
    import bisect

    import numpy as np

    if not cas or not commands:
        raise ValueError('no CAS blocks or no commands to compare')
    ends = sorted(cas)
    block_ns = float(np.median(np.diff(ends))) if len(ends) > 1 else 0.0
    cmds = sorted(commands)
    late = 0
    for (_, prev_start, prev_end, _), (_, _, _, arrival) in itertools.pairwise(cmds):
        if prev_end <= prev_start:
            continue
        j = bisect.bisect_right(ends, prev_end)  # the first block that runs past the window
        if j < len(ends) and arrival > cas[ends[j]]:
            late += 1
    over = sum(1 for stamp, _, _, t in cmds if stamp in cas and t - cas[stamp] > block_ns)
    first = cmds[0][0]
    stamps = {c[0] for c in cmds}
    missing = sum(1 for end in cas if end >= first and end not in stamps)
    return {
        'late': late,
        'over_one_block': over,
        'missing': missing,
        'block_ms': block_ns * 1e-6,
    }


def _read_run(
    bag: Path,
) -> tuple[dict[int, int], list[tuple[int, int, int, int]], dict[int, int], float | None]:
    """CAS receive times, the commands (see :func:`late_commands`), the harmonic
    estimates' receive times (stamp [ns, bag time] -> receive time [ns]) and the amplifier's
    starved time [ms] (mount_sim's latest ``starved_ms_total`` on ``/diagnostics``, None
    without one)."""
    from acm_bag.replay import BagSource

    cas: dict[int, int] = {}
    harmonic: dict[int, int] = {}
    commands = []
    starved_ms = None
    with BagSource(bag) as src:
        src.require(('/engine/cas', '/acm/coil_command'), why='the run is judged from them')
        topics = ('/engine/cas', '/acm/harmonic', '/acm/coil_command', '/diagnostics')
        for m in src.messages([t for t in topics if t in src.topics]):
            msg = src.decode(m)
            if m.topic == '/diagnostics':
                for st in msg.status:
                    kv = {v.key: v.value for v in st.values}
                    if st.name.endswith('/mount_sim') and 'starved_ms_total' in kv:
                        starved_ms = float(kv['starved_ms_total'])
                continue
            if m.topic == '/engine/cas':
                cas[msg.window_end_ns] = m.log_time_ns
                continue
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            if m.topic == '/acm/harmonic':
                harmonic[stamp] = m.log_time_ns
                continue
            n = len(msg.current_1_a)
            end = msg.start_time_ns + (
                round(n * 1e9 / msg.sample_rate_hz) if msg.sample_rate_hz > 0 else 0
            )
            commands.append((stamp, msg.start_time_ns, end, m.log_time_ns))
    return cas, commands, harmonic, starved_ms


def record_vehicle_bag(bag: Path, *, duration_s: float, log_dir: Path) -> None:
    """A vehicle bag (idle in D, the vehicle topics) of ``duration_s`` sim time at ``bag``."""
    from acm_tools.graph_runner import record_graph
    from acm_tools.sample_bags import VEHICLE_TOPICS

    record_graph(
        bag,
        log_dir,
        topics=list(VEHICLE_TOPICS),
        nodes=[],
        engine_args=['-p', 'scenario:=idle_d'],
        duration_s=duration_s,
    )


def bench_realtime(bag: Path, *, duration_s: float, out: Path, fifo_priority: int = 0) -> dict:
    """Replay ``duration_s`` of ``bag`` at 1x wall time through the wall-clock graph.

    Returns the figures (see the module notes); the run's bag and logs stay in
    ``out/realtime`` (``out/realtime_fifo`` with ``fifo_priority`` > 0: the nodes under
    SCHED_FIFO with that priority, the replay and the recorder 10 above).

    Raises
    ------
    RuntimeError
        A node or the replay failed (the log folder in the message).
    """
    import numpy as np

    from acm_tools.bench.latency import latency_stats
    from acm_tools.graph_runner import GraphRunner

    folder = out / ('realtime_fifo' if fifo_priority > 0 else 'realtime')
    instruments = fifo_priority + 10 if fifo_priority > 0 else 0
    run_bag = folder / 'run'
    if run_bag.exists():
        shutil.rmtree(run_bag)
    runner = GraphRunner(folder / 'logs')
    try:
        runner.start(
            'acm_bag',
            'record',
            args=[str(run_bag), '--topics', *RECORDED],
            participant=False,
            fifo_priority=instruments,
        )
        nodes = [
            runner.start(p, e, '-p', 'sync_blocks:=false', fifo_priority=fifo_priority)
            for p, e in NODES
        ]
        deadline = time.monotonic() + 60.0
        while not all(f'{n.name} ready' in n.output() for n in nodes):
            if time.monotonic() > deadline or runner.failed():
                raise RuntimeError(f'the nodes did not start; logs in {folder / "logs"}')
            time.sleep(0.2)
        runner.sample()
        cpu0 = {n.name: n.cpu_s for n in nodes}  # their start-up is not the run's
        replay = runner.start(
            'acm_bag',
            'replay',
            args=[str(bag), '--wall', '--no-clock', '--duration', f'{duration_s:g}'],
            participant=False,
            fifo_priority=instruments,
        )
        # replay holds its first message until every topic has a matched subscriber.
        t0 = time.monotonic()
        next_note = 10.0
        while replay.proc.poll() is None:
            if time.monotonic() - t0 > duration_s * 3 + 60:
                raise RuntimeError(f'replay did not finish; logs in {folder / "logs"}')
            if time.monotonic() - t0 >= next_note:
                progress(f'realtime: {next_note:.0f} s of about {duration_s:g} s')
                next_note += 10.0
            runner.sample()
            time.sleep(0.2)
        runner.sample()
        cpu1 = {n.name: n.cpu_s for n in nodes}
        time.sleep(0.5)  # the last commands reach the recorder
    finally:
        codes = runner.stop()
    if replay.proc.returncode != 0 or any(c not in (0, None) for c in codes.values()):
        raise RuntimeError(f'a node failed ({codes}); logs in {folder / "logs"}')
    cas, commands, harmonic, starved_ms = _read_run(run_bag)
    cmd = {c[0]: c[3] for c in commands}
    lat = latency_stats(cas, cmd)
    if lat is None:
        raise ValueError(f'{run_bag}: no /engine/cas block with a matching /acm/coil_command')
    # The two stages of the path: the estimator (CAS block -> its estimate) and the
    # controller (estimate -> the command computed from it), paired by stamp.
    stages = {
        'estimator': latency_stats(cas, harmonic),
        'controller': latency_stats(harmonic, cmd),
    }
    late = late_commands(cas, commands)
    blocks = len(cas)
    cpu = {name: (cpu1[name] - cpu0[name]) * 1e3 / max(blocks, 1) for name in cpu1}
    return {
        'bag': str(bag),
        'duration_s': duration_s,
        'cas_blocks': blocks,
        'commands': len(commands),
        **{f'latency_{k}': v for k, v in lat.items() if k != 'blocks'},
        'stages_ms': {
            name: {k: round(v, 3) for k, v in st.items() if k != 'blocks'}
            for name, st in stages.items()
            if st is not None
        },
        **late,
        'amplifier_starved_ms': starved_ms,
        'cpu_ms_per_block': {k: round(float(v), 3) for k, v in cpu.items()},
        'replay_wall_s': round(float(np.ptp(list(cas.values()))) * 1e-9, 2) if cas else 0.0,
        'run_bag': str(run_bag),
        'fifo_priority': fifo_priority,
        'machine_reference': machine_reference(),
    }


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``acm-bench realtime`` (its options) with the top parser's ``subparsers``."""
    p = subparsers.add_parser(
        'realtime', help='vehicle bag at 1x wall time through the wall-clock graph'
    )
    p.add_argument(
        'bag',
        nargs='?',
        type=Path,
        default=None,
        help='vehicle bag to replay (default: record one of the idle in D first)',
    )
    p.add_argument('--duration', type=float, default=60.0, help='wall time to replay [s]')
    p.add_argument(
        '--fifo',
        type=int,
        default=0,
        metavar='PRIORITY',
        help='run the nodes under SCHED_FIFO with this priority, the replay and the recorder '
        '10 above (needs root or CAP_SYS_NICE); results in realtime_fifo.json',
    )
    add_out(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """``acm-bench realtime`` with the parsed ``args``; the exit code."""
    if not duration_ok(args.duration):
        return 2
    from acm_bag.errors import BagError
    from acm_tools.graph_runner import fifo_allowed

    if args.fifo < 0:
        error(f'--fifo {args.fifo}: expected a SCHED_FIFO priority (0: the default scheduler)')
        return 2
    if args.fifo > 0:
        why = fifo_allowed(args.fifo + 10)
        if why:
            error(f'--fifo {args.fifo}: {why}')
            return 2
    out = out_folder(args)
    bag = args.bag
    if bag is not None and not Path(bag).exists():
        error(f'{bag}: no such bag')
        return 2
    try:
        if bag is None:
            bag = out / 'realtime' / 'vehicle_idle_d'
            progress(f'realtime: recording a {args.duration + 1:g} s vehicle bag into {bag}')
            record_vehicle_bag(
                bag, duration_s=args.duration + 1.0, log_dir=out / 'realtime' / 'logs_bag'
            )
        progress(
            f'realtime: replaying {args.duration:g} s of {bag} at 1x wall time through '
            'mount_sim, estimator and controller (wall-clock mode, no block protocol)'
        )
        res = bench_realtime(Path(bag), duration_s=args.duration, out=out, fifo_priority=args.fifo)
    except (BagError, ValueError) as exc:
        error(str(exc))
        return 2
    except RuntimeError as exc:
        error(str(exc))
        return 1
    name = 'realtime_fifo' if args.fifo > 0 else 'realtime'
    (out / f'{name}.json').write_text(json.dumps(res, indent=2))
    cpu = ', '.join(f'{k} {v:.2f} ms' for k, v in res['cpu_ms_per_block'].items())
    sched = f', SCHED_FIFO {args.fifo}' if args.fifo > 0 else ''
    print(
        f'| wall-clock graph{sched}, {res["cas_blocks"]} blocks | median | p99 | max |\n'
        '|---|---|---|---|\n'
        f'| CAS block -> coil command [ms] | {res["latency_median_ms"]:.1f} | '
        f'{res["latency_p99_ms"]:.1f} | {res["latency_max_ms"]:.1f} |\n'
        + ''.join(
            f'| {STAGE_ROWS[name]} [ms] | {st["median_ms"]:.1f} | {st["p99_ms"]:.1f} | '
            f'{st["max_ms"]:.1f} |\n'
            for name, st in res['stages_ms'].items()
        )
        + '\n'
        f"late commands (after the amplifier's window ran out): {res['late']}; over one "
        f'block ({res["block_ms"]:.0f} ms): {res["over_one_block"]}; blocks without a '
        f'command: {res["missing"]}\n'
        f'the amplifier without a command (its own count, after it first followed one): '
        + ('-' if res['amplifier_starved_ms'] is None else f'{res["amplifier_starved_ms"]:g} ms')
        + f'\nCPU per block: {cpu}\n'
        f"results in {out / (name + '.json')}, the run's bag and logs in {out / name}"
    )
    return 0
