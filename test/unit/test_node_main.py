"""acm_graph.node_main: the teardown watchdog ends a process whose ROS teardown hangs."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import time

import pytest


def _run(code: str) -> tuple[subprocess.CompletedProcess, float]:
    t0 = time.monotonic()
    r = subprocess.run(
        [sys.executable, '-c', textwrap.dedent(code)], capture_output=True, text=True, timeout=60
    )
    return r, time.monotonic() - t0


def test_a_hanging_teardown_ends_with_its_exit_code_and_one_line():
    r, wall = _run("""
        import time
        from acm_graph.node_main import teardown_watchdog
        teardown_watchdog('demo_node', 3, timeout_s=0.3)
        time.sleep(30)   # a teardown that never returns
    """)
    assert r.returncode == 3
    assert wall < 20
    first = r.stderr.strip().splitlines()[0]
    assert first == 'demo_node: ROS teardown did not finish within 0.3 s; exiting'
    assert 'line 5' in r.stderr  # where it hung: the sleep


def test_a_teardown_that_finishes_is_left_alone():
    r, _ = _run("""
        import time
        from acm_graph.node_main import teardown_watchdog
        guard = teardown_watchdog('demo_node', 3, timeout_s=0.3)
        guard.cancel()
        time.sleep(0.6)
        print('finished')
    """)
    assert r.returncode == 0 and r.stdout.strip() == 'finished' and not r.stderr


def test_an_oversized_array_is_named_before_it_is_taken():
    from types import SimpleNamespace

    from acm_graph.msg_arrays import MAX_ARRAY, oversized

    ok = SimpleNamespace(data=[0.0] * 200, order=[2.0])
    assert oversized(ok, ('data',), 'samples') == ''
    huge = SimpleNamespace(data=range(MAX_ARRAY['samples'] + 1), order=[2.0] * 17)
    assert oversized(huge, ('data',), 'samples') == (
        f'data has {MAX_ARRAY["samples"] + 1} elements, more than the '
        f'{MAX_ARRAY["samples"]} a message may carry'
    )
    assert 'order has 17 elements' in oversized(huge, ('order',), 'orders')


@pytest.mark.parametrize(
    'args, says',
    [
        (
            ['--ros-args', '--params-file', '/nonexistent.yaml'],
            "Couldn't parse params file: '--params-file /nonexistent.yaml'",
        ),
        (['--ros-args', '-p'], "Couldn't parse trailing -p flag"),
        (['--ros-args', '-p', 'participants:=5'], 'participants must be a list'),
    ],
)
def test_a_bad_ros_argument_is_one_line_and_exit_2(args, says):
    import subprocess

    from helpers.procs import node_argv

    proc = subprocess.run(
        [*node_argv('acm_plant_sim', 'engine_sim'), *args],
        capture_output=True,
        text=True,
        timeout=60,
        stdin=subprocess.DEVNULL,
        check=False,
    )
    assert proc.returncode == 2, proc.stderr
    ours = [line for line in proc.stderr.splitlines() if line.startswith('engine_sim: ')]
    assert len(ours) == 1 and says in ours[0], proc.stderr
    assert 'Traceback' not in proc.stderr and ', at /' not in ours[0]


def test_the_start_up_objects_are_left_out_of_later_collections():
    # In its own interpreter: a full collection after quiet_collector walks only new objects.
    r, _ = _run("""
        import gc, time
        import numpy  # noqa: F401 (a start-up's worth of objects)
        from acm_graph.node_main import quiet_collector
        before = len(gc.get_objects())
        quiet_collector()
        print(gc.get_freeze_count() >= before // 2, len(gc.get_objects()) < before // 10)
    """)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ['True', 'True']
