"""The controller against oversized messages from outside its graph, over DDS.

A message whose arrays are beyond the node's bounds (``acm_graph.msg_arrays.MAX_ARRAY``)
is refused, and the memory it took is given back: rclpy's deserialised copy when the
callback returns, the DDS reader's payload because the project's Fast DDS profile
(``src/acm_graph/config/fastdds_localhost.xml``) gives the controller's input readers
the DYNAMIC history memory policy. With the rmw's default PREALLOCATED_WITH_REALLOC
the reader kept a payload as large as the largest sample it ever held: 351 MB RSS for
good after one 5 M-element /acm/harmonic (83 MB before, issue 29).
"""

from __future__ import annotations

import array
import threading
import time

import pytest

from helpers.procs import TestNode, node_argv, wait_for

pytestmark = pytest.mark.ros

ELEMENTS = 5_000_000  # in every array of the oversized message (40 MB each)
RSS_LIMIT_MB = 150.0  # after the refusal (about 85 MB before the message)
GIVE_BACK_S = 2.0  # from the refusal to below RSS_LIMIT_MB
BLOCK_NS = 10_000_000


def _rss_mb(pid: int) -> float:
    with open(f'/proc/{pid}/status') as f:
        for line in f:
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024.0
    raise RuntimeError(f'no VmRSS for pid {pid}')


def _stamp(header, t_ns: int) -> None:
    header.stamp.sec = t_ns // 1_000_000_000
    header.stamp.nanosec = t_ns % 1_000_000_000


def _estimate(t_ns: int, values: array.array | None = None):
    """A valid order-2 estimate at ``t_ns``; with ``values``, every array is ``values``."""
    from acm_msgs.msg import HarmonicEstimate

    def one(v: float) -> array.array:
        return values if values is not None else array.array('d', [v])

    m = HarmonicEstimate(
        valid=True,
        status=HarmonicEstimate.STATUS_OK,
        crank_angle_rad=0.0,
        engine_speed_rad_s=78.54,
        engine_speed_rpm=750.0,
        load=0.25,
        window_s=0.16,
        order=one(2.0),
        frequency_hz=one(25.0),
        amplitude_n=one(30.0),
        phase_rad=one(0.5),
        speed_amplitude_rad_s=one(2.0),
        speed_phase_rad=one(0.1),
        quality=one(0.9),
    )
    _stamp(m.header, t_ns)
    return m


def _sense(t_ns: int, values: array.array):
    """A coil-sense block at ``t_ns`` whose four arrays are ``values``."""
    from acm_msgs.msg import CoilSense

    m = CoilSense(
        start_time_ns=t_ns - BLOCK_NS,
        sample_rate_hz=20000.0,
        sequence=1,
        state=CoilSense.STATE_ACTIVE,
        supply_voltage_v=13.5,
        voltage_1_v=values,
        voltage_2_v=values,
        current_1_a=values,
        current_2_a=values,
    )
    _stamp(m.header, t_ns)
    return m


class _PeakRss:
    """The largest VmRSS of a process, sampled every 20 ms in a thread."""

    def __init__(self, pid: int) -> None:
        self.pid = pid
        self.peak_mb = 0.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            self.peak_mb = max(self.peak_mb, _rss_mb(self.pid))
            self._stop.wait(0.02)

    def stop(self) -> float:
        self._stop.set()
        self._thread.join(timeout=1.0)
        return self.peak_mb


@pytest.mark.parametrize(
    ('topic', 'field'), [('/acm/harmonic', 'order'), ('/acm/coil_sense', 'voltage_1_v')]
)
def test_an_oversized_input_is_refused_its_memory_given_back_and_commands_go_on(
    spawn, topic, field
):
    from diagnostic_msgs.msg import DiagnosticArray

    from acm_graph import qos
    from acm_msgs.msg import CoilCommand, CoilSense, HarmonicEstimate

    name = topic.rsplit('/', 1)[-1]
    ctl = spawn(
        node_argv('acm_controller', 'controller', '-p', 'sync_blocks:=false'),
        name=f'ctl_oversized_{name}',
    )
    probe = TestNode(f'probe_oversized_{name}')
    try:
        estimates = probe.node.create_publisher(HarmonicEstimate, '/acm/harmonic', qos.DATA)
        senses = probe.node.create_publisher(CoilSense, '/acm/coil_sense', qos.DATA)
        commands = probe.subscribe(CoilCommand, '/acm/coil_command', qos.DATA)
        diags = probe.subscribe(DiagnosticArray, '/diagnostics', qos.DIAGNOSTICS)
        wait_for(
            lambda: estimates.get_subscription_count() and senses.get_subscription_count(),
            timeout=30.0,
            what="the controller's input readers",
        )
        wait_for(
            lambda: (
                probe.matched(commands, '/acm/coil_command', 'controller')
                and probe.matched(diags, '/diagnostics', 'controller')
            ),
            timeout=30.0,
            what="the controller's /acm/coil_command and /diagnostics",
        )
        t0_ns = time.time_ns()
        k = 0

        def feed(n: int) -> None:
            nonlocal k
            for _ in range(n):
                k += 1
                estimates.publish(_estimate(t0_ns + k * BLOCK_NS))
                time.sleep(0.005)

        feed(30)
        wait_for(
            lambda: len(probe.messages('/acm/coil_command')) >= 20,
            timeout=10.0,
            what='commands from valid estimates',
        )
        before_mb = _rss_mb(ctl.proc.pid)

        peak = _PeakRss(ctl.proc.pid)
        big = array.array('d', bytes(8 * ELEMENTS))
        k += 1
        if topic == '/acm/harmonic':
            estimates.publish(_estimate(t0_ns + k * BLOCK_NS, big))
        else:
            senses.publish(_sense(t0_ns + k * BLOCK_NS, big))
        del big
        wait_for(
            lambda: f'{name} message refused: {field} has {ELEMENTS} elements' in ctl.output(),
            timeout=30.0,
            what='the refusal',
            poll=0.01,
        )
        refused_at = time.monotonic()
        at_refusal_mb = _rss_mb(ctl.proc.pid)
        try:
            after_mb = wait_for(
                lambda: (r := _rss_mb(ctl.proc.pid)) < RSS_LIMIT_MB and r,
                timeout=GIVE_BACK_S,
                what=f'the controller below {RSS_LIMIT_MB:g} MB RSS',
            )
        except TimeoutError:
            after_mb = _rss_mb(ctl.proc.pid)
        given_back_s = time.monotonic() - refused_at
        time.sleep(max(0.0, refused_at + GIVE_BACK_S - time.monotonic()))
        settled_mb = _rss_mb(ctl.proc.pid)
        peak_mb = peak.stop()
        print(
            f'\n{topic} with {ELEMENTS} elements an array: controller RSS before '
            f'{before_mb:.0f} MB, peak {peak_mb:.0f} MB, at the refusal {at_refusal_mb:.0f} MB, '
            f'{after_mb:.0f} MB {given_back_s:.2f} s after it, {settled_mb:.0f} MB '
            f'{GIVE_BACK_S:g} s after it'
        )
        assert max(after_mb, settled_mb) < RSS_LIMIT_MB, (
            f'{after_mb:.0f} MB RSS {given_back_s:.2f} s and {settled_mb:.0f} MB '
            f'{GIVE_BACK_S:g} s after the refusal ({before_mb:.0f} MB before, '
            f'peak {peak_mb:.0f} MB)'
        )

        # It keeps commanding, and says what it refused.
        n_before = len(probe.messages('/acm/coil_command'))
        feed(30)
        wait_for(
            lambda: len(probe.messages('/acm/coil_command')) >= n_before + 20,
            timeout=10.0,
            what='commands after the refusal',
        )
        last = probe.messages('/acm/coil_command')[-1]
        assert last.enable and len(last.current_1_a) > 0

        def said_refused() -> bool:
            return any(
                kv.key == 'refused_messages' and kv.value == f'{name}:1'
                for arr in probe.messages('/diagnostics')
                for status in arr.status
                for kv in status.values
            )

        wait_for(said_refused, timeout=10.0, what=f'refused_messages {name}:1 in /diagnostics')
        assert _rss_mb(ctl.proc.pid) < RSS_LIMIT_MB
        assert ctl.poll() is None, ctl.tail()
    finally:
        probe.close()
