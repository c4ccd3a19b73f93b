"""Start and stop the graph's nodes as separate processes, without ``launch``.

``launch``/``launch_ros`` are not on PyPI; this is the small part of them the
project's tools need: run each node's installed executable (the file ``ros2
run PKG EXE`` would start) with ROS arguments, in its own session, with its
output in a log file; watch CPU time and resident memory; stop everything
with SIGINT to each process group, then SIGKILL after a timeout.

A node outlives nothing that started it: each is started with the kernel's
parent-death signal (Linux ``PR_SET_PDEATHSIG``, SIGTERM), so when the tool
is killed (``timeout``, SIGKILL, a crash) before it could stop them, its nodes
end too instead of staying on the ROS domain, where the next graph that
claims it would find them.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import psutil

__all__ = [
    'FIFO_ENV',
    'GraphRunner',
    'NodeRun',
    'abort_then_kill',
    'die_with_parent',
    'executable_path',
    'fifo_allowed',
    'keep_dds_local',
    'pick_domain_id',
    'record_graph',
]


def executable_path(package: str, executable: str) -> Path:
    """Path of an installed node executable, ``<prefix>/lib/<package>/<executable>``.

    Looks through ``AMENT_PREFIX_PATH`` like ``ros2 run`` does.
    """
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if not prefix:
            continue
        exe = Path(prefix) / 'lib' / package / executable
        if exe.is_file():
            return exe
    raise FileNotFoundError(
        f'no executable {executable!r} of package {package!r} on AMENT_PREFIX_PATH '
        '(source env.sh, or run make setup)'
    )


_PR_SET_PDEATHSIG = 1

#: Environment of a node started under SCHED_FIFO (what the caller's environment does not
#: set itself): OpenBLAS without worker threads, whose wait for work is a busy loop. At a
#: real-time priority such loops are the likely cause of a start that never ended
#: (``acm-bench realtime --fifo`` in ``make bench``): mount_sim and the estimator each held a
#: core at 94 % (the kernel's real-time limit is 95 %) for a minute, the controller starved,
#: and mount_sim was still in scipy's ``expm`` when aborted. The nodes' arrays are far too
#: small for BLAS threads to pay.
FIFO_ENV = {'OPENBLAS_NUM_THREADS': '1', 'OMP_NUM_THREADS': '1'}


def _fifo_child(priority: int):
    """``preexec_fn``: :func:`die_with_parent`, then SCHED_FIFO ``priority``."""

    def child() -> None:
        die_with_parent()
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))

    return child


def fifo_allowed(priority: int) -> str | None:
    """None when this process may start children under SCHED_FIFO ``priority``, else why not.

    Tried on a short-lived child (CAP_SYS_NICE or root is needed, and a priority in the
    policy's range).
    """
    low, high = os.sched_get_priority_min(os.SCHED_FIFO), os.sched_get_priority_max(os.SCHED_FIFO)
    if not low <= priority <= high:
        return f'SCHED_FIFO priority {priority} outside {low}..{high}'
    try:
        subprocess.run(
            ['true'],
            preexec_fn=_fifo_child(priority),
            check=True,
        )
    except (OSError, subprocess.SubprocessError) as exc:
        return f'cannot start a process under SCHED_FIFO priority {priority} here ({exc})'
    return None


def die_with_parent() -> None:
    """``preexec_fn`` for a child process: SIGTERM when its parent dies (Linux; else nothing)."""
    parent = os.getppid()
    with contextlib.suppress(OSError, AttributeError):
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    if os.getppid() != parent:  # the parent died before the signal was armed
        os.kill(os.getpid(), signal.SIGTERM)


LOCALHOST_PROFILE = 'fastdds_localhost.xml'
"""The Fast DDS profile env.sh sets (src/acm_graph/config): UDP on loopback only."""


def keep_dds_local(env: dict[str, str]) -> None:
    """Keep the DDS traffic of processes started with ``env`` on this machine.

    With the project's loopback profile in effect (env.sh's default) the profile
    alone decides (``ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT``: the rmw's own
    localhost mode would open sockets on every interface again); without it, the
    rmw's ``LOCALHOST`` discovery range.
    """
    profile = env.get('FASTRTPS_DEFAULT_PROFILES_FILE', '')
    local = Path(profile).name == LOCALHOST_PROFILE
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SYSTEM_DEFAULT' if local else 'LOCALHOST'
    env.pop('ROS_LOCALHOST_ONLY', None)


def pick_domain_id() -> int:
    """A ROS domain id for a private run, from this process id (1..100)."""
    return 1 + os.getpid() % 100


def _claim_domain() -> tuple[int, object | None]:
    """A ROS domain id reserved with domain_coordinator (as the test suite reserves its
    own), from 100 down, so that two graphs on one machine never share a domain; the
    held reservation is returned for release. Without domain_coordinator: the pid pick."""
    try:
        from domain_coordinator import domain_id
    except ImportError:
        return pick_domain_id(), None
    ids = iter(range(100, 0, -1))
    claim = domain_id(lambda: next(ids))
    return int(claim.__enter__()), claim


@dataclass
class NodeRun:
    """One running node process and its measurements."""

    name: str
    argv: list[str]
    log_path: Path
    proc: subprocess.Popen
    started: float = field(default_factory=time.monotonic)
    peak_rss_bytes: int = 0
    rss_samples: list[tuple[float, int]] = field(default_factory=list)
    cpu_s: float = 0.0
    participant: bool = True  # answers the block protocol (engine_sim waits for it)

    def sample(self) -> None:
        """Record the process's resident memory and CPU time now."""
        try:
            p = psutil.Process(self.proc.pid)
            rss = p.memory_info().rss
            t = p.cpu_times()
            self.cpu_s = t.user + t.system
        except psutil.Error:
            return
        self.peak_rss_bytes = max(self.peak_rss_bytes, rss)
        self.rss_samples.append((time.monotonic() - self.started, rss))

    def output(self) -> str:
        return self.log_path.read_text(errors='replace') if self.log_path.exists() else ''


def abort_then_kill(proc: subprocess.Popen, grace_s: float = 3.0) -> None:
    """SIGABRT a process that ignored SIGINT (its faulthandler logs where it hangs), then
    SIGKILL its process group."""
    with contextlib.suppress(ProcessLookupError):
        os.kill(proc.pid, signal.SIGABRT)
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(timeout=grace_s)
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)


class GraphRunner:
    """A set of node processes sharing one environment (ROS domain, discovery range).

    Parameters
    ----------
    log_dir : Path
        Where each node's combined stdout/stderr goes (``<name>.log``).
    domain_id : int, optional
        ROS_DOMAIN_ID for all nodes; by default one reserved with domain_coordinator
        until :meth:`stop` (see :func:`_claim_domain`).
    """

    def __init__(self, log_dir: Path, *, domain_id: int | None = None) -> None:
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = dict(os.environ)
        self._claim = None
        if domain_id is None:
            domain_id, self._claim = _claim_domain()
        self.env['ROS_DOMAIN_ID'] = str(domain_id)
        keep_dds_local(self.env)
        self.env['PYTHONUNBUFFERED'] = '1'
        # A node that hangs on SIGINT gets SIGABRT before SIGKILL: the tracebacks of all
        # its threads land in its log.
        self.env['PYTHONFAULTHANDLER'] = '1'
        self.nodes: list[NodeRun] = []

    def start(
        self,
        package: str,
        executable: str,
        *ros_args: str,
        name: str | None = None,
        args: list[str] | None = None,
        participant: bool = True,
        fifo_priority: int = 0,
    ) -> NodeRun:
        """Start ``ros2 run package executable [args] --ros-args ros_args``.

        ``participant=False`` for a node that does not take part in the block
        protocol (a recorder without ``--sync``): the time source does not wait for it.
        ``fifo_priority`` > 0: the process and every thread it starts run under the real-time
        policy SCHED_FIFO with that priority (check :func:`fifo_allowed` first), with one
        BLAS thread (:data:`FIFO_ENV`).
        """
        exe = executable_path(package, executable)
        argv = [sys.executable, str(exe), *(args or [])]
        if ros_args:
            argv += ['--ros-args', *ros_args]
        name = name or executable
        log_path = self.log_dir / f'{name}.log'
        log = log_path.open('wb')
        proc = subprocess.Popen(
            argv,
            stdout=log,
            stderr=subprocess.STDOUT,
            env=self.env if fifo_priority <= 0 else {**FIFO_ENV, **self.env},
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            preexec_fn=die_with_parent if fifo_priority <= 0 else _fifo_child(fifo_priority),
        )
        log.close()
        run = NodeRun(name, argv, log_path, proc, participant=participant)
        self.nodes.append(run)
        return run

    def start_time_source(
        self, *ros_args: str, duration_s: float, name: str = 'engine_sim'
    ) -> NodeRun:
        """Start engine_sim as the sim-time source, with every node started so far as a
        participant of the block protocol, for ``duration_s`` of sim time."""
        plist = '[' + ','.join(f"'{n.name}'" for n in self.nodes if n.participant) + ']'
        return self.start(
            'acm_plant_sim',
            'engine_sim',
            *ros_args,
            '-p',
            f'duration_s:={duration_s}',
            '-p',
            f'participants:={plist}',
            name=name,
        )

    def sample(self) -> None:
        """Sample memory and CPU of every running node."""
        for n in self.nodes:
            if n.proc.poll() is None:
                n.sample()

    def wait(self, run: NodeRun, *, timeout_s: float, sample_period_s: float = 0.5) -> int:
        """Wait for one node to exit, sampling all nodes meanwhile; return its exit code."""
        deadline = time.monotonic() + timeout_s
        while run.proc.poll() is None:
            if time.monotonic() > deadline:
                raise TimeoutError(f'{run.name} did not finish within {timeout_s:g} s')
            self.sample()
            time.sleep(sample_period_s)
        return run.proc.returncode

    def failed(self) -> list[NodeRun]:
        """Nodes that already exited with a non-zero code."""
        return [n for n in self.nodes if n.proc.poll() not in (None, 0)]

    def stop(self, timeout_s: float = 10.0) -> dict[str, int]:
        """SIGINT every process group, SIGABRT then SIGKILL stragglers; exit codes by name."""
        for n in reversed(self.nodes):
            if n.proc.poll() is None:
                n.sample()
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(n.proc.pid, signal.SIGINT)
        deadline = time.monotonic() + timeout_s
        codes = {}
        for n in self.nodes:
            try:
                n.proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                abort_then_kill(n.proc)
            codes[n.name] = n.proc.returncode
        if self._claim is not None:
            self._claim.__exit__(None, None, None)
            self._claim = None
        return codes


def record_graph(
    bag: Path,
    log_dir: Path,
    *,
    topics: list[str] | tuple[str, ...],
    nodes: list[tuple[str, ...]],
    engine_args: list[str] | tuple[str, ...],
    duration_s: float,
) -> None:
    """Record one sim-time run of the graph to ``bag`` (replaced if there).

    ``record --sync --topics ...`` and the ``nodes`` (``(package, executable,
    *ros_args)``) are started, then engine_sim (``engine_args``) as the time
    source with all of them as participants; the call returns when engine_sim
    has simulated ``duration_s``.

    Raises
    ------
    RuntimeError
        A node failed (its exit codes and the log folder in the message).
    """
    import shutil

    bag = Path(bag)
    if bag.exists():
        shutil.rmtree(bag)
    runner = GraphRunner(log_dir)
    try:
        runner.start('acm_bag', 'record', args=[str(bag), '--sync', '--topics', *topics])
        for package, executable, *ros_args in nodes:
            runner.start(package, executable, *ros_args)
        engine = runner.start_time_source(
            *engine_args, '-p', 'settle_s:=1.0', duration_s=duration_s
        )
        rc = runner.wait(engine, timeout_s=duration_s * 60 + 120)
    finally:
        codes = runner.stop()
    if rc != 0 or any(c not in (0, None) for c in codes.values()):
        raise RuntimeError(f'{bag.name}: a node failed ({codes}); logs in {log_dir}')
