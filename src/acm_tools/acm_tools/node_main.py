"""The Jazzy ``main()`` idiom, once for every node of the graph.

``rclpy.init``; build the node; spin; ``KeyboardInterrupt`` and
``ExternalShutdownException`` (SIGINT, SIGTERM) end it with exit code 0; a
configuration error (an out-of-range parameter, a missing or malformed file)
ends it with one line on stderr and exit code 2, never a traceback; finally
the node is destroyed and rclpy shut down. Nodes spin on a
``SingleThreadedExecutor``. (rclpy's experimental ``EventsExecutor`` of
Jazzy has less overhead per callback, but with it the nodes' steady-clock
timers and the block protocol stalled in a trial here; it is not used.)
"""

from __future__ import annotations

import sys
from collections.abc import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from acm_model.errors import ModelError

__all__ = ['CONFIG_ERRORS', 'make_executor', 'run_node']

#: Exceptions that mean "bad configuration": one line, exit code 2.
CONFIG_ERRORS: tuple[type[BaseException], ...] = (ModelError,)


def make_executor() -> SingleThreadedExecutor:
    """The executor every node of the graph spins on."""
    return SingleThreadedExecutor()


def run_node(name: str, factory: Callable[[], Node], *, args: list[str] | None = None,
             config_errors: tuple[type[BaseException], ...] = (),
             run: Callable[[Node, object], None] | None = None) -> int:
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
    rclpy.init(args=args)
    node = None
    executor = None
    try:
        node = factory()
        executor = make_executor()
        executor.add_node(node)
        if run is not None:
            run(node, executor)
        else:
            executor.spin()
    except errors as exc:
        print(f'{name}: {exc}', file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
