"""``acm-bench messages``: what one message of the graph costs a node on this machine (#14).

Two processes, the graph's executor (:func:`acm_graph.node_main.make_executor`) and QoS
(:mod:`acm_graph.qos`): this one publishes ``--count`` messages of one type, one every
``--period-ms``, to a peer process that takes them; for each type of the graph, at the
size a 10 ms block gives it. Per message, CPU time [us]:

build
    The publisher's main thread making the message (the nodes' own way:
    :mod:`acm_graph.msg_arrays` for the arrays).
publish
    Its main thread in ``publish()`` (conversion, serialization, hand-over to DDS).
take
    The peer's main thread in ``spin_once`` with the callback that counts the message
    (DDS take, conversion to a Python message).
DDS threads
    The other threads of both processes (Fast DDS's receive and event threads), per message.

``acm-bench summary`` multiplies the cheapest of these by the publishes and takes a block
costs each node of the full graph (``acm-bench profile``'s call counts) into the CPU the
messages alone need a block, and so the speed the graph could reach on this machine's
cores if the nodes computed nothing (:func:`message_floor`). Writes ``messages.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

from acm_tools.bench.common import add_out, error, out_folder, progress

__all__ = ['CASES', 'add_parser', 'bench_messages', 'message_floor', 'peer_main', 'run']

#: Message types of the graph and their size in a 10 ms block (idle to 3000 rev/min).
CASES = {
    'BlockDone': 'a participant report, 3 topics',
    'PulseTrain': 'a CAS block, 20 edges',
    'SampledSignal': 'a 20 kHz signal block, 200 samples',
    'CoilCommand': 'a flux command window, 2 x 600 samples',
}


def _message(case: str, seq: int):
    """One message of ``case`` (built as the nodes build theirs)."""
    import numpy as np

    from acm_graph.msg_arrays import f64, i64

    if case == 'BlockDone':
        from acm_msgs.msg import BlockDone

        m = BlockDone(node='/mount_sim', block_end_ns=seq * 10_000_000, sequence=seq)
        m.topics = ['/lab/transmitted_force', '/acm/coil_sense', '/lab/runner_position']
        m.published = [seq, seq, seq]
        return m
    if case == 'PulseTrain':
        from acm_msgs.msg import PulseTrain

        m = PulseTrain(sensor=0, teeth_per_rev=60, missing_teeth=2, sequence=seq)
        m.edge_time_ns = i64(seq * 10_000_000 + np.arange(20) * 333_000)
        return m
    if case == 'SampledSignal':
        from acm_msgs.msg import SampledSignal

        m = SampledSignal(sample_rate_hz=20000.0, sequence=seq, quantity='force', unit='N')
        m.data = f64(np.sin(np.arange(200) * 0.01 + seq))
        return m
    from acm_msgs.msg import CoilCommand

    m = CoilCommand(sample_rate_hz=20000.0, sequence=seq, enable=True, mode=6)
    m.flux_1_wb = f64(np.linspace(0.0, 0.01, 600))
    m.flux_2_wb = f64(np.linspace(0.01, 0.0, 600))
    return m


def _qos(case: str):
    from acm_graph import qos

    return qos.SYNC_DONE if case == 'BlockDone' else qos.DATA


def _type(case: str):
    import acm_msgs.msg as msgs

    return getattr(msgs, case)


#: The environment that puts a process on the runner's ROS domain and discovery range.
_DDS_ENV = ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_LOCALHOST_ONLY')


def _process_cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def peer_main(argv: list[str] | None = None) -> None:
    """The taking side: ``--case C --count N``; prints one JSON line when done."""
    p = argparse.ArgumentParser()
    p.add_argument('--case', required=True)
    p.add_argument('--count', type=int, required=True)
    a = p.parse_args(argv)
    import rclpy

    from acm_graph.node_main import make_executor

    rclpy.init()
    node = rclpy.create_node('msg_probe_take')
    got = {'n': 0, 'first': None}

    def on_msg(_msg) -> None:
        got['n'] += 1

    node.create_subscription(_type(a.case), '/msg_probe', on_msg, _qos(a.case))
    ex = make_executor()
    ex.add_node(node)
    print('ready', flush=True)
    t_main = t_proc = 0.0
    last = time.monotonic()
    # (up to 30 s for the first message, the sender's discovery; then 5 s between two)
    while got['n'] < a.count and time.monotonic() - last < (5.0 if got['first'] else 30.0):
        before = got['n']
        ex.spin_once(timeout_sec=0.1)
        if got['n'] > before:
            last = time.monotonic()
            if got['first'] is None:  # measure from the first message on
                got['first'] = got['n']
                t_main, t_proc = time.thread_time(), _process_cpu_s()
    n = got['n'] - (got['first'] or 0)
    main_s = time.thread_time() - t_main
    other_s = _process_cpu_s() - t_proc - main_s
    print(json.dumps({'received': got['n'], 'measured': n, 'main_s': main_s, 'other_s': other_s}))
    node.destroy_node()
    rclpy.try_shutdown()


def _one(node, case: str, count: int, period_s: float, env: dict, log) -> dict:
    from acm_tools.graph_runner import die_with_parent

    pub = node.create_publisher(_type(case), '/msg_probe', _qos(case))
    peer = subprocess.Popen(
        [
            sys.executable,
            '-c',
            'from acm_tools.bench.messages import peer_main; peer_main()',
            '--case',
            case,
            '--count',
            str(count),
        ],
        stdout=subprocess.PIPE,
        text=True,
        env=env,
        preexec_fn=die_with_parent,
    )
    try:
        assert peer.stdout is not None
        if peer.stdout.readline().strip() != 'ready':
            raise RuntimeError(f'the taking process for {case} did not start')
        deadline = time.monotonic() + 20.0
        while pub.get_subscription_count() < 1:
            if time.monotonic() > deadline:
                raise RuntimeError(f'the taking process for {case} was not discovered')
            time.sleep(0.05)
        time.sleep(0.5)  # (the match completes on both sides)
        build = publish = 0.0
        t_proc, t_main = _process_cpu_s(), time.thread_time()
        next_t = time.monotonic()
        for seq in range(1, count + 1):
            c0 = time.thread_time()
            m = _message(case, seq)
            c1 = time.thread_time()
            pub.publish(m)
            c2 = time.thread_time()
            build += c1 - c0
            publish += c2 - c1
            next_t += period_s
            pause = next_t - time.monotonic()
            if pause > 0:
                time.sleep(pause)
        pub_other = _process_cpu_s() - t_proc - (time.thread_time() - t_main)
        out, _ = peer.communicate(timeout=30.0)
    finally:
        if peer.poll() is None:
            peer.kill()
            peer.wait()
        node.destroy_publisher(pub)
    res = json.loads(out.strip().splitlines()[-1])
    if res['received'] != count or res['measured'] < 1:
        raise RuntimeError(f'{case}: {res["received"]} of {count} messages taken')
    n = res['measured']
    row = {
        'case': case,
        'what': CASES[case],
        'sent': count,
        'received': res['received'],
        'build_us': 1e6 * build / count,
        'publish_us': 1e6 * publish / count,
        'take_us': 1e6 * res['main_s'] / n,
        'dds_threads_us': 1e6 * (max(pub_other, 0.0) / count + max(res['other_s'], 0.0) / n),
    }
    log(
        f'  {case:14s} build {row["build_us"]:6.1f}  publish {row["publish_us"]:6.1f}  '
        f'take {row["take_us"]:6.1f}  DDS threads {row["dds_threads_us"]:6.1f} us a message '
        f'({row["received"]} of {count} taken)'
    )
    return row


def bench_messages(*, count: int = 2000, period_s: float = 0.002, log=print) -> dict:
    """Each :data:`CASES` type, ``count`` messages one every ``period_s`` (see the module)."""
    import tempfile

    import rclpy

    from acm_tools.graph_runner import GraphRunner

    t0 = time.monotonic()
    with tempfile.TemporaryDirectory() as logs:
        runner = GraphRunner(Path(logs))  # (a ROS domain of its own, DDS on this machine)
        env = runner.env
        saved = {k: os.environ.get(k) for k in _DDS_ENV}
        for k in _DDS_ENV:  # this process publishes on the same domain
            if k in env:
                os.environ[k] = env[k]
            else:
                os.environ.pop(k, None)
        rclpy.init()
        try:
            node = rclpy.create_node('msg_probe_publish')
            rows = [_one(node, c, count, period_s, env, log) for c in CASES]
            node.destroy_node()
        finally:
            rclpy.try_shutdown()
            runner.stop()
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
    return {
        'count': count,
        'period_s': period_s,
        'cases': rows,
        'wall_s': time.monotonic() - t0,
        'cpu_count': os.cpu_count(),
    }


def message_floor(messages: dict, profile: dict, *, block_s: float = 0.01) -> dict | None:
    """What the full graph's messages alone cost a block, from the cheapest message here.

    ``profile``: ``acm-bench profile``'s JSON (its ``publish`` and ``spin_once`` calls a
    block per node; every delivery, timer or report is one ``spin_once``). Each publish
    costs at least the cheapest ``publish_us`` and each ``spin_once`` the cheapest
    ``take_us``; each publish is taken at least once, with the cheapest ``dds_threads_us``.
    The CPU a block this gives is a lower bound, and ``cores * block_s`` over it an upper
    bound of the graph's speed with nodes that computed nothing. None without the counts.
    """
    cases = messages.get('cases') or []
    if not cases:
        return None
    pub = min(c['publish_us'] for c in cases)
    take = min(c['take_us'] for c in cases)
    dds = min(c['dds_threads_us'] for c in cases)
    pubs = takes = 0.0
    for n in profile.get('nodes', {}).values():
        calls = {t['function']: t['calls'] for t in n.get('top', [])}
        p = [v for k, v in calls.items() if k.endswith('_rclpy_pybind11.publish>')]
        s = [v for k, v in calls.items() if k.endswith('_rclpy_pybind11.spin_once>')]
        if not p or not s:
            return None
        pubs += p[0] / profile['blocks']
        takes += s[0] / profile['blocks']
    cpu_ms = 1e-3 * (pubs * (pub + dds) + takes * take)
    cores = int(messages.get('cpu_count') or 1)
    return {
        'publishes_per_block': pubs,
        'spins_per_block': takes,
        'cpu_ms_per_block': cpu_ms,
        'cores': cores,
        'max_realtime_factor': cores * block_s * 1e3 / cpu_ms,
    }


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``acm-bench messages`` (its options) with the top parser's ``subparsers``."""
    p = subparsers.add_parser('messages', help='what one message of the graph costs a node')
    p.add_argument('--count', type=int, default=2000, help='messages of each type (default 2000)')
    add_out(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """``acm-bench messages`` with the parsed ``args``; the exit code."""
    if not 10 <= args.count <= 1_000_000:
        error(f'--count {args.count}: expected 10 to 1000000 messages')
        return 2
    out = out_folder(args)
    progress(f'messages: {args.count} of each of {len(CASES)} types between two processes')
    try:
        res = bench_messages(count=args.count, log=progress)
    except RuntimeError as exc:
        error(str(exc))
        return 1
    (out / 'messages.json').write_text(json.dumps(res, indent=2))
    progress(f'results in {out / "messages.json"}')
    return 0
