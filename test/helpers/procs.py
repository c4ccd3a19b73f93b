"""Launch-free control of real ROS processes for the integration tests."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, ClassVar

from acm_tools.graph_runner import die_with_parent, keep_dds_local

__all__ = ['NodeProcess', 'TestNode', 'node_argv', 'ros_environment', 'wait_for']


def ros_environment(extra: dict[str, str] | None = None) -> dict[str, str]:
    """The current environment with this run's ROS domain and localhost discovery."""
    env = dict(os.environ)
    keep_dds_local(env)
    env['PYTHONUNBUFFERED'] = '1'
    env['PYTHONFAULTHANDLER'] = '1'  # a hang on SIGINT is dumped by SIGABRT (see stop)
    if extra:
        env.update(extra)
    return env


def node_argv(package: str, executable: str, *ros_args: str) -> list[str]:
    """argv that runs ``ros2 run PACKAGE EXECUTABLE --ros-args ...`` without the ros2 CLI.

    The console script installed under ``install/<pkg>/lib/<pkg>/`` is run
    with this interpreter, exactly the file ``ros2 run`` would start.
    """
    top = Path(__file__).resolve().parents[2]
    exe = top / 'install' / package / 'lib' / package / executable
    if not exe.exists():
        raise FileNotFoundError(f'{exe} is missing: run `make setup`')
    argv = [sys.executable, str(exe)]
    if ros_args:
        argv += ['--ros-args', *ros_args]
    return argv


class NodeProcess:
    """One spawned process in its own session, output captured to a log file."""

    def __init__(self, argv: list[str], *, name: str, log_dir: Path, env: dict[str, str]) -> None:
        self.name = name
        self.argv = argv
        self.log_path = log_dir / f'{name}.log'
        self.expected_exit = False
        self._log = self.log_path.open('wb')
        self.proc = subprocess.Popen(
            argv,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            env=env,
            start_new_session=True,
            stdin=subprocess.DEVNULL,
            preexec_fn=die_with_parent,  # no node outlives a killed test run
        )

    def poll(self) -> int | None:
        return self.proc.poll()

    def wait(self, timeout: float) -> int:
        return self.proc.wait(timeout=timeout)

    def signal(self, sig: int) -> None:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, sig)

    def kill(self) -> None:
        """SIGKILL the process group (a crash, as far as the graph can tell)."""
        self.expected_exit = True
        self.signal(signal.SIGKILL)
        self.proc.wait(timeout=10)

    def stop(self, timeout: float = 10.0) -> int:
        """SIGINT the process group; after ``timeout`` s SIGABRT, then SIGKILL; the exit code."""
        if self.proc.poll() is None:
            self.signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                # Where it hangs goes to its log (PYTHONFAULTHANDLER), then it is killed.
                from acm_tools.graph_runner import abort_then_kill

                abort_then_kill(self.proc)
        self._log.close()
        return self.proc.returncode

    def output(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(errors='replace')

    def tail(self, n: int = 30) -> str:
        return '\n'.join(self.output().splitlines()[-n:])


def wait_for(
    predicate: Callable[[], Any], *, timeout: float, what: str, poll: float = 0.02
) -> Any:
    """Poll ``predicate`` until it returns a truthy value or ``timeout`` s pass."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise TimeoutError(f'timed out after {timeout} s waiting for {what}')
        time.sleep(poll)


class TestNode:
    """An rclpy node in the test process with its own context and a spin thread.

    Received messages are appended to ``self.received[topic]``.
    """

    __test__ = False  # not a pytest test class
    #: Nodes not closed yet: a test that fails before its ``close`` leaves them to the
    #: suite's teardown (a spinning thread left at exit aborts the interpreter).
    open_nodes: ClassVar[set[TestNode]] = set()

    def __init__(self, name: str = 'acm_test_probe') -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.received: dict[str, list[Any]] = {}
        self._lock = threading.Lock()
        self._stop = False
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()
        TestNode.open_nodes.add(self)

    def _spin(self) -> None:
        while not self._stop and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def subscribe(self, msg_type: Any, topic: str, qos: Any = 50) -> Any:
        """Keep every message of ``topic``; the subscription (to wait for its match)."""
        self.received.setdefault(topic, [])

        def _cb(msg: Any) -> None:
            with self._lock:
                self.received[topic].append(msg)

        return self.node.create_subscription(msg_type, topic, _cb, qos)

    def matched(self, sub: Any, topic: str, node: str) -> bool:
        """Whether ``node`` publishes ``topic`` and ``sub`` is matched to every publisher
        of it in the graph (a volatile reader matched late loses what came before)."""
        infos = self.node.get_publishers_info_by_topic(topic)
        others = [i for i in infos if i.node_name != self.node.get_name()]
        return any(i.node_name == node for i in others) and sub.get_publisher_count() >= len(
            others
        )

    def observe(self, topics: dict[str, Any]) -> str:
        """Subscribe to ``topics`` (name -> message type) as a block-protocol observer.

        The time source must list the returned node name among its
        participants: it then starts only once every topic here has a
        publisher, and never runs ahead of what this node has received.
        """
        from acm_graph import qos
        from acm_graph.observer import BlockObserver
        from acm_graph.sim_sync import ParticipantSettings

        self.observer = BlockObserver(
            self.node, topics=topics.keys(), settings=ParticipantSettings(block_timeout_s=10.0)
        )
        for topic, msg_type in topics.items():
            self.received.setdefault(topic, [])

            def _cb(msg: Any, topic: str = topic) -> None:
                with self._lock:
                    self.received[topic].append(msg)
                self.observer.received(topic)

            self.node.create_subscription(msg_type, topic, _cb, qos.DATA)
        return self.node.get_name()

    def messages(self, topic: str) -> list[Any]:
        with self._lock:
            return list(self.received.get(topic, []))

    def close(self) -> None:
        if self not in TestNode.open_nodes:
            return
        TestNode.open_nodes.discard(self)
        self._stop = True
        self._thread.join(timeout=5)
        self.executor.shutdown()
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)
