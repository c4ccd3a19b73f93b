"""The Jazzy ``main()`` idiom, once for every node of the graph.

``rclpy.init``; build the node; spin; ``KeyboardInterrupt`` and
``ExternalShutdownException`` (SIGINT, SIGTERM) end it with exit code 0; a
configuration error (an out-of-range parameter, a missing or malformed file)
ends it with one line on stderr and exit code 2, never a traceback (so do a
command-line argument outside ``--ros-args`` and a parameter the node does not
declare, which each node refuses with
:func:`~acm_graph.ros_settings.check_overrides`); finally
the node is destroyed and rclpy shut down.

Nodes spin on rclpy's ``EventsExecutor`` (``rclpy.experimental``, in C++).
The ``SingleThreadedExecutor`` rebuilds its wait set in Python at every
wake-up; that was two thirds of the full graph's CPU in ``acm-bench plant
--full``, and the EventsExecutor about halves the graph's CPU. Jazzy's
``EventsExecutor.spin()`` never runs timers (that is what stalled the block
protocol in an earlier trial); its ``spin_once()`` does, so :func:`spin`
loops on ``spin_once``. Its ``spin_until_future_complete()`` runs timers too and
spends less per message (one turn of the Python loop per callback less: 37-50 us
against 63 us a message received in a one-off trial, 3-9 % of a node's CPU in the
graph), but in these Jazzy wheels it leaks about 32 bytes a call (30000 calls: +0.97 MB
of RSS, with one future or a new one each time; ``spin_once`` +0.0 MB): at a call a
block, 10-35 MB an hour for a time source. It is not used. ``ACM_EXECUTOR=single`` in
the environment selects the ``SingleThreadedExecutor`` again.

SIGINT and SIGTERM only set a flag (rclpy's own handler is off): the spin
loop ends at its next turn and the node shuts down outside any callback. With
rclpy's handler the context was shut down from whatever callback the signal
interrupted, and now and then the EventsExecutor did not return from that
(a controller stopped by SIGINT was still there 10 s later).

With ``ACM_PROFILE_DIR`` set in the environment the node runs under
``cProfile`` and writes ``<name>.prof`` there when it stops (``acm-bench
profile`` reads them: where each node's time goes, per block).

The ROS teardown after the loop (executor, node, context: DDS participant
deletion) runs under a watchdog (:func:`teardown_watchdog`): on a slow spell
of the machine a recorder's teardown once did not finish within 10 s, with its
bag already closed. Past :data:`TEARDOWN_S` the process says so in one line,
dumps where it hangs, and exits with the code it would have returned.
"""

from __future__ import annotations

import contextlib
import cProfile
import faulthandler
import gc
import os
import re
import signal
import sys
import threading
import time
from collections.abc import Callable

import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

from acm_model.errors import ModelError

__all__ = [
    'CONFIG_ERRORS',
    'TEARDOWN_S',
    'make_executor',
    'quiet_collector',
    'run_node',
    'spin',
    'spin_once',
    'stop_requested',
    'teardown_watchdog',
]

_STOP: list[int] = []  # signals received (SIGINT, SIGTERM)


def _on_signal(signum, frame) -> None:
    _STOP.append(signum)


def stop_requested() -> bool:
    """True once SIGINT or SIGTERM has arrived (or rclpy was shut down)."""
    return bool(_STOP) or not rclpy.ok()


#: Longest ROS teardown (executor, node, context) before the process exits anyway [s].
TEARDOWN_S = 5.0


def teardown_watchdog(name: str, exit_code: int, timeout_s: float = TEARDOWN_S) -> threading.Timer:
    """A started timer that ends the process with ``exit_code`` if teardown takes too long.

    Cancel it when the teardown is done. Only for after the node's own work
    is finished (outputs flushed, a bag closed): it skips what is left.
    """

    def _fire() -> None:
        print(
            f'{name}: ROS teardown did not finish within {timeout_s:g} s; exiting',
            file=sys.stderr,
            flush=True,
        )
        faulthandler.dump_traceback(file=sys.stderr, all_threads=True)
        os._exit(exit_code)

    timer = threading.Timer(timeout_s, _fire)
    timer.daemon = True
    timer.start()
    return timer


#: Exceptions that mean "bad configuration": one line, exit code 2.
CONFIG_ERRORS: tuple[type[BaseException], ...] = (ModelError,)


def make_executor() -> Executor:
    """The executor every node of the graph spins on (see the module notes)."""
    if os.environ.get('ACM_EXECUTOR', 'events') == 'single':
        return SingleThreadedExecutor()
    from rclpy.experimental import EventsExecutor

    return EventsExecutor()


def quiet_collector() -> None:
    """Move everything the start-up made into the collector's permanent generation.

    Python's full (generation 2) collection walks every tracked object: with the modules,
    numpy, rclpy and the node itself that took 20-70 ms in mount_sim, the estimator and
    the controller, about once a minute, and on the wall clock such a pause delays a
    coil command past its window (``acm-bench realtime``). Frozen, the collections walk
    only what the run allocates (none over 2 ms in the same runs). Called once, after the
    node is built.
    """
    gc.collect()
    gc.freeze()


def spin_once(executor: Executor, timeout_s: float) -> None:
    """Run one callback or wait up to ``timeout_s``; ``ExternalShutdownException`` after shutdown.

    (Once rclpy is shut down, e.g. by SIGINT, the EventsExecutor returns at
    once where the SingleThreadedExecutor raises: both raise here.)
    """
    if stop_requested():
        raise ExternalShutdownException()
    executor.spin_once(timeout_sec=timeout_s)


def spin(executor: Executor) -> None:
    """Run callbacks until a stop signal (or until rclpy is shut down)."""
    while not stop_requested():
        executor.spin_once(timeout_sec=0.1)


def rcl_message(exc: BaseException) -> str:
    """The first sentence-like part of an rcl error, without its C source locations."""
    text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    text = text.removeprefix('failed to initialize rcl: ')
    return re.sub(r',? at /\S+:\d+', '', text).strip()


def run_node(
    name: str,
    factory: Callable[[], Node],
    *,
    args: list[str] | None = None,
    config_errors: tuple[type[BaseException], ...] = (),
    run: Callable[[Node, object], None] | None = None,
) -> int:
    """Run a node until shutdown; return the process exit code.

    Parameters
    ----------
    name : str
        Program name for error lines (``'mount_sim: ...'``).
    factory : callable
        Builds the node (after ``rclpy.init``).
    args : list of str, optional
        Command-line arguments for ``rclpy.init``.
    config_errors : tuple of exception types
        Further exception types that mean bad configuration.
    run : callable, optional
        ``run(node, executor)`` instead of spinning (a time source's own loop).
    """
    errors = CONFIG_ERRORS + tuple(config_errors)
    argv = list(sys.argv if args is None else args)
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except RCLError as exc:
        # A bad --ros-args (a missing or unparsable --params-file, a malformed -p): rcl's
        # message, without its source locations, in one line.
        print(f'{name}: {rcl_message(exc)}', file=sys.stderr)
        return 2
    stray = remove_ros_args(argv)[1:]
    if stray:
        rclpy.try_shutdown()
        print(
            f'{name}: unknown argument {stray[0]!r}: the node takes ROS arguments only '
            '(--ros-args -p NAME:=VALUE, --params-file FILE)',
            file=sys.stderr,
        )
        return 2
    signal.signal(signal.SIGINT, _on_signal)
    signal.signal(signal.SIGTERM, _on_signal)
    node = None
    executor = None
    rc = 0
    profile_dir = os.environ.get('ACM_PROFILE_DIR')
    # Main-thread CPU time, so that waiting in the executor costs nothing.
    profiler = cProfile.Profile(time.thread_time) if profile_dir else None
    if profiler is not None:
        profiler.enable()
    try:
        node = factory()
        executor = make_executor()
        executor.add_node(node)
        quiet_collector()
        if run is not None:
            run(node, executor)
        else:
            spin(executor)
    except errors as exc:
        text = str(exc)
        print(text if text.startswith(f'{name}: ') else f'{name}: {text}', file=sys.stderr)
        rc = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if profiler is not None:
            profiler.disable()
            with contextlib.suppress(OSError):
                os.makedirs(profile_dir, exist_ok=True)
                profiler.dump_stats(os.path.join(profile_dir, f'{name}.prof'))
        guard = teardown_watchdog(name, rc)
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        guard.cancel()
    return rc
