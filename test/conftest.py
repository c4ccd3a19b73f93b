"""Fixtures shared by the whole suite: an isolated ROS domain and real node processes.

Integration tests start every node as its own process with ``sys.executable``
(the venv's interpreter, which finds the ROS libraries by itself), in a new
session, on this run's own ``ROS_DOMAIN_ID`` with discovery kept on localhost,
and stop it with SIGINT to its process group (SIGKILL after a timeout).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

TOP = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

from acm_tools.graph_runner import keep_dds_local  # noqa: E402
from helpers.procs import NodeProcess, ros_environment  # noqa: E402

MARKERS = (
    'ros: spawns real rclpy processes talking over DDS',
    'slow: a unit test of more than a second or two (left out of make test-fast)',
)
"""The suite's markers, registered here so that every way of running it knows them
(``make test`` from the top, ``colcon test`` from each package's folder)."""


def pytest_configure(config: pytest.Config) -> None:
    for marker in MARKERS:
        config.addinivalue_line('markers', marker)
    config.addinivalue_line(
        'filterwarnings', "ignore:module 'sre_constants' is deprecated:DeprecationWarning"
    )
    if not os.environ.get('AMENT_PREFIX_PATH'):
        raise pytest.UsageError(
            'the workspace environment is not set: run the suite with `make test` '
            '(or `source env.sh` first)'
        )


@pytest.fixture(scope='session')
def ros_domain() -> Iterator[int]:
    """A ROS domain id claimed for this test session (domain_coordinator)."""
    from domain_coordinator import domain_id

    with domain_id() as did:
        os.environ['ROS_DOMAIN_ID'] = str(did)
        keep_dds_local(os.environ)  # type: ignore[arg-type]
        yield did


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo) -> Iterator:
    """Keep each phase's report on the test item (``spawn`` reads whether the test failed)."""
    outcome = yield
    report = outcome.get_result()
    setattr(item, f'report_{report.when}', report)


@pytest.fixture
def spawn(ros_domain: int, tmp_path: Path, request: pytest.FixtureRequest) -> Iterator:
    """Factory: ``spawn(argv, name=...)`` starts a process; all are stopped at teardown.

    Each process must exit cleanly (code 0) on SIGINT, or the test fails. When the test
    failed, the end of every process's log goes to the test's report (stderr of the
    teardown), so that a failure that does not repeat can still be read afterwards.
    """
    started: list[NodeProcess] = []

    def _spawn(argv: list[str], *, name: str, env: dict[str, str] | None = None) -> NodeProcess:
        proc = NodeProcess(argv, name=name, log_dir=tmp_path, env=ros_environment(env))
        started.append(proc)
        return proc

    yield _spawn
    problems = []
    for proc in reversed(started):
        rc = proc.stop()
        if rc != 0 and not proc.expected_exit:
            problems.append(f'{proc.name} exited with {rc}:\n{proc.tail()}')
    call = getattr(request.node, 'report_call', None)
    if call is not None and call.failed:
        for proc in started:
            head = f'--- {proc.name} ({proc.log_path}), last 60 lines:'
            print(f'{head}\n{proc.tail(60)}', file=sys.stderr)
    if problems:
        pytest.fail('\n'.join(problems))


@pytest.fixture(autouse=True)
def _close_test_nodes() -> Iterator[None]:
    """Close the probes a test left open (it failed before its own ``close``)."""
    yield
    from helpers.procs import TestNode

    for node in list(TestNode.open_nodes):
        node.close()


@pytest.fixture
def rclpy_node(ros_domain: int) -> Iterator:
    """An rclpy node in the test process, on its own context, with a spinning executor."""
    from helpers.procs import TestNode

    node = TestNode()
    try:
        yield node
    finally:
        node.close()
