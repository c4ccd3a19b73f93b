"""engine_sim and mount_sim as real processes on the sim-time block protocol."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from helpers.procs import TestNode, node_argv, ros_environment, wait_for

pytestmark = pytest.mark.ros

HELPERS = Path(__file__).resolve().parents[1] / 'helpers'


def _collect(node, topic):
    msgs = sorted(node.messages(topic), key=lambda m: m.start_time_ns)
    return msgs


def _run_plant(
    spawn, *, tag, duration_s=1.0, extra_participants=(), mount_args=(), engine_args=()
):
    """Run the plant; return (engine, mount, probe) with the probe's messages kept
    (mount_sim's block reports among them)."""
    from diagnostic_msgs.msg import DiagnosticArray

    from acm_graph import qos
    from acm_msgs.msg import BlockDone, CoilSense, SampledSignal

    probe = TestNode(f'probe_{tag}')
    name = probe.observe({'/lab/transmitted_force': SampledSignal, '/acm/coil_sense': CoilSense})
    diag = probe.subscribe(DiagnosticArray, '/diagnostics', qos.DIAGNOSTICS)
    probe.subscribe(BlockDone, qos.done_topic('mount_sim'), qos.SYNC_DONE)
    participants = ['mount_sim', name, *extra_participants]
    plist = '[' + ','.join(f"'{p}'" for p in participants) + ']'
    mount = spawn(node_argv('acm_plant_sim', 'mount_sim', *mount_args), name=f'mount_{tag}')
    # /diagnostics is volatile: the probe's reader must be matched before the run starts.
    wait_for(
        lambda: probe.matched(diag, '/diagnostics', 'mount_sim'),
        timeout=30.0,
        what="the probe's /diagnostics reader matched to mount_sim",
    )
    engine = spawn(
        node_argv(
            'acm_plant_sim',
            'engine_sim',
            '-p',
            'scenario:=idle_d',
            '-p',
            f'duration_s:={duration_s}',
            '-p',
            f'participants:={plist}',
            '-p',
            'settle_s:=1.0',
            *engine_args,
        ),
        name=f'engine_{tag}',
    )
    n_blocks = round(duration_s / 0.01)
    wait_for(lambda: engine.poll() is not None, timeout=120.0, what='engine_sim to finish')
    assert engine.wait(5) == 0, engine.tail()
    wait_for(
        lambda: len(probe.messages('/lab/transmitted_force')) >= n_blocks,
        timeout=20.0,
        what='all transmitted-force blocks',
    )
    mount.stop()
    probe.close()
    return engine, mount, probe


def test_plant_runs_in_lockstep_and_repeats_bit_identically(spawn):
    traces = []
    for tag in ('a', 'b'):
        engine, _, probe = _run_plant(spawn, tag=tag)
        blocks = _collect(probe, '/lab/transmitted_force')
        assert len(blocks) == 100
        starts = [m.start_time_ns for m in blocks]
        assert starts == [i * 10_000_000 for i in range(100)]
        traces.append(np.concatenate([np.asarray(m.data) for m in blocks]))
        assert '0 deadline misses' in engine.output(), engine.tail()
    assert np.abs(traces[0]).max() > 1.0  # the idle engine really shakes the mount
    assert np.array_equal(traces[0], traces[1])


def test_lab_instruments_nobody_reads_are_not_published(spawn):
    # The probe reads the chassis force, not the engine force or the runner: mount_sim's
    # reports count what it published on each output topic.
    from acm_graph import qos

    _, _, probe = _run_plant(spawn, tag='unread', duration_s=0.3)
    reports = [m for m in probe.messages(qos.done_topic('mount_sim')) if m.block_end_ns > 0]
    assert reports, 'no block report of mount_sim'
    counts = dict(zip(reports[-1].topics, reports[-1].published, strict=True))
    assert counts['/lab/transmitted_force'] == 30
    assert counts['/acm/coil_sense'] == 30
    assert counts['/lab/engine_force'] == 0
    assert counts['/lab/runner_displacement'] == 0


def test_amplifier_fails_safe_to_zero_current_within_20_ms(spawn):
    commander = spawn(
        [
            sys.executable,
            str(HELPERS / 'coil_commander.py'),
            '--ros-args',
            '-p',
            'stop_after_s:=0.4',
        ],
        name='commander',
    )
    _, _, probe = _run_plant(
        spawn,
        tag='fs',
        duration_s=0.8,
        extra_participants=['coil_commander'],
        mount_args=('-p', "command_publishers:=['coil_commander']"),
    )
    commander.stop()
    sense = _collect(probe, '/acm/coil_sense')
    i1 = np.concatenate([np.asarray(m.current_1_a) for m in sense])
    t = (
        np.concatenate(
            [
                m.start_time_ns + np.arange(len(m.current_1_a)) * 1e9 / m.sample_rate_hz
                for m in sense
            ]
        )
        * 1e-9
    )
    assert i1[(t > 0.2) & (t < 0.4)].min() > 1.4  # following the commands
    # The last command window was published after the block ending at 0.40 s
    # and covers 30 ms: it expires at 0.43 s.
    expiry = 0.43
    assert np.abs(i1[t > expiry + 0.020]).max() < 1e-3
    assert np.abs(i1[(t > 0.40) & (t < expiry - 0.001)]).min() > 1.4
    # The amplifier's own count of the time without a command, once it had followed
    # them: from the expiry to the end (0.37 s), not the start before the first command.
    last = {}
    for arr in probe.messages('/diagnostics'):
        for st in arr.status:
            if st.name.endswith('/mount_sim'):
                last = {kv.key: kv.value for kv in st.values}
    starved = float(last['starved_ms_total'])
    assert abs(starved - (0.8 - expiry) * 1e3) < 1.0, last
    assert int(last['failsafe_steps_total']) > round(starved * 200)  # the start counts there


def test_commands_of_a_node_that_is_not_a_configured_controller_are_refused(spawn):
    commander = spawn(
        [sys.executable, str(HELPERS / 'coil_commander.py'), '--ros-args'], name='intruder'
    )
    # Default command_publishers (controller, fxlms_controller): coil_commander is not one.
    # (The probe's /diagnostics reader is matched to mount_sim before the run: a reader of
    # its own, made beside the run, matched late in 1 of 2 fresh clones and saw nothing.)
    _, _, probe = _run_plant(
        spawn, tag='intruder', duration_s=0.6, extra_participants=['coil_commander']
    )
    commander.stop()
    sense = _collect(probe, '/acm/coil_sense')
    i1 = np.concatenate([np.asarray(m.current_1_a) for m in sense])
    assert len(i1) > 0 and np.abs(i1).max() < 1e-3  # never obeyed: the coils stay at zero
    mount = [
        s
        for a in probe.messages('/diagnostics')
        for s in a.status
        if s.hardware_id == 'acm_mount' and 'coil_commander' in s.message
    ]
    assert mount, 'mount_sim never named the intruder in /diagnostics'
    assert all(s.level == s.ERROR for s in mount)
    values = {v.key: v.value for v in mount[-1].values}
    assert int(values['commands_refused_foreign_publisher']) > 0


def test_bad_parameters_are_refused_with_one_line(ros_domain):
    env = ros_environment()
    for pkg, exe, arg, needle in (
        ('acm_plant_sim', 'engine_sim', 'scenario:=fly', 'scenario'),
        ('acm_plant_sim', 'engine_sim', 'block_s:=-0.01', 'block_s'),
        ('acm_plant_sim', 'mount_sim', 'integration_rate_hz:=12345.0', 'integration_rate_hz'),
        ('acm_plant_sim', 'mount_sim', 'supply_voltage_v:=-3.0', 'supply_voltage_v'),
        ('acm_estimator', 'estimator', 'gain_map_file:=/nonexistent/map.yaml', 'map.yaml'),
        ('acm_estimator', 'estimator', 'min_rpm:=-5.0', 'min_rpm'),
        ('acm_controller', 'controller', 'mode:=turbo', 'mode'),
        ('acm_controller', 'controller', 'watchdog_s:=0.0', 'watchdog_s'),
    ):
        r = subprocess.run(
            node_argv(pkg, exe, '-p', arg), capture_output=True, text=True, timeout=60, env=env
        )
        assert r.returncode == 2, (exe, arg, r.stderr)
        lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
        assert len(lines) == 1 and needle in lines[0], (exe, arg, r.stderr)
        assert 'Traceback' not in r.stderr


def test_unknown_parameters_and_stray_arguments_are_refused_with_one_line(ros_domain):
    # ROS itself ignores a parameter no node declares: a misspelled name would run
    # with the default. Each node refuses it and names the nearest parameter.
    env = ros_environment()
    for pkg, exe, arg, nearest in (
        ('acm_plant_sim', 'engine_sim', 'participant:=x', 'participants'),
        ('acm_plant_sim', 'mount_sim', 'supply_voltage:=12.0', 'supply_voltage_v'),
        ('acm_estimator', 'estimator', 'gain_map_fle:=x.yaml', 'gain_map_file'),
        ('acm_controller', 'controller', 'watchdog_s_:=0.5', 'watchdog_s'),
        ('acm_controller', 'fxlms_controller', 'step_sise:=0.1', 'step_size'),
        ('acm_controller', 'controller', 'zzz:=1', None),
    ):
        r = subprocess.run(
            node_argv(pkg, exe, '-p', arg), capture_output=True, text=True, timeout=60, env=env
        )
        assert r.returncode == 2, (exe, arg, r.stderr)
        lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
        name = arg.split(':=')[0]
        assert len(lines) == 1 and f"unknown parameter '{name}'" in lines[0], (exe, r.stderr)
        if nearest:
            assert f"did you mean '{nearest}'" in lines[0], lines[0]
        assert 'ready' not in r.stdout + r.stderr  # refused before the node says it runs
    argv = [*node_argv('acm_controller', 'controller'), '--bogus']
    r = subprocess.run(argv, capture_output=True, text=True, timeout=60, env=env)
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip() == (
        "controller: unknown argument '--bogus': the node takes ROS arguments only "
        '(--ros-args -p NAME:=VALUE, --params-file FILE)'
    )


def test_engine_sim_takes_the_nodes_that_said_hello_by_default(spawn):
    # Started by hand: mount_sim first, then engine_sim with default parameters
    # (participants ['auto']): it waits for mount_sim each block, and mount_sim first
    # says what it waits for.
    mount = spawn(node_argv('acm_plant_sim', 'mount_sim'), name='mount_auto')
    wait_for(
        lambda: 'waiting for the sim-time source' in mount.output(),
        timeout=30.0,
        what='mount_sim to say it waits for a time source',
    )
    engine = spawn(
        node_argv('acm_plant_sim', 'engine_sim', '-p', 'duration_s:=0.5'), name='engine_auto'
    )
    wait_for(lambda: engine.poll() is not None, timeout=120.0, what='engine_sim to finish')
    assert engine.wait(5) == 0, engine.tail()
    assert "waiting for ['/mount_sim']" in engine.output(), engine.tail()
    assert '0 deadline misses' in engine.output(), engine.tail()
    mount.stop()


def test_a_node_started_alone_says_once_a_second_what_it_waits_for(spawn):
    from diagnostic_msgs.msg import DiagnosticArray

    from acm_graph import qos

    probe = TestNode('probe_waiting')
    probe.subscribe(DiagnosticArray, '/diagnostics', qos.DIAGNOSTICS)
    try:
        mount = spawn(node_argv('acm_plant_sim', 'mount_sim'), name='mount_alone')

        def waiting():
            return [
                s
                for a in probe.messages('/diagnostics')
                for s in a.status
                if s.hardware_id == 'acm_mount' and 'waiting for the sim-time source' in s.message
            ]

        wait_for(lambda: len(waiting()) >= 3, timeout=30.0, what='three waiting diagnostics')
    finally:
        probe.close()
    assert all(s.level == s.WARN for s in waiting())
    lines = [ln for ln in mount.output().splitlines() if 'waiting for the sim-time source' in ln]
    assert len(lines) >= 3, mount.tail()
