"""The node's process: ROS start-up, the executor, and a clean end on SIGINT and SIGTERM.

The signal handlers only raise a flag; the loop spins in slices of :data:`SLICE_S` (a
slice runs every callback that comes up in it, so the loop's own Python work is 20 passes
a second, not one per callback), and every callback of the node is bounded in wall time
(inputs are O(1), a timer callback stops catching up after ``CATCH_UP_WALL_S``, a step's
model time is budgeted), so the node ends, its recording closed, within a fraction of a
second whatever it is doing.
"""
from __future__ import annotations

import os
import signal
import sys
import threading
from typing import Callable

import rclpy
from rclpy.context import Context
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from ..errors import TireTerrainError
from .dds import use_writer_profile

__all__ = ["SLICE_S", "make_executor", "run"]

#: Longest wait of the loop for work before it looks at the stop flag again [s].
SLICE_S = 0.05


def make_executor(context: Context | None = None) -> Executor:
    """The node's executor: rclpy's events executor where this rclpy has it, else the single-threaded one.

    At 1 kHz steps and some 2000 input messages a second the executor's own work per
    callback dominates; the wait-set executor rebuilds and scans its wait set in Python
    for every callback, the events executor queues ready entities in C++ (measured:
    about a third of the CPU time per timer callback).
    """
    try:
        from rclpy.experimental import EventsExecutor
    except ImportError:
        return SingleThreadedExecutor(context=context)
    return EventsExecutor(context=context)


def run(factory: Callable[[], Node], name: str, args: list[str] | None = None, end_process: bool = False) -> int:
    """Start ROS with ``args``, make the node, spin it until SIGINT or SIGTERM, then close it.

    The node's ``close()`` (if it has one) runs before it is destroyed, so a recording is
    closed properly either way. Returns 2 when ROS refuses the arguments or the node
    cannot start (a :class:`TireTerrainError`, logged as fatal), else 0.

    With ``end_process`` the process ends right there (``os._exit`` after flushing the
    standard streams): the recording is closed and synced and rclpy, its logging
    included, is shut down by then, and what remains, the interpreter's and the DDS
    library's own teardown, took 1.4 s on this machine under load (against 0.05 s).
    """
    stop = threading.Event()  # the handlers only raise this flag: no write is cut short
    previous = {s: signal.signal(s, lambda signum, frame: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    logger = rclpy.logging.get_logger(name)
    node: Node | None = None
    profile = use_writer_profile()  # before ROS starts: Fast DDS reads it when the participant is made
    try:
        try:
            rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        except Exception as exc:  # noqa: BLE001 - rcl refuses the arguments (e.g. a parameter file it cannot parse)
            logger.fatal(f"cannot start: {exc}")
            return 2
        try:
            node = factory()
        except TireTerrainError as exc:
            logger.fatal(f"cannot start: {exc}")
            return 2
        if profile is not None:
            logger.info(f"Fast DDS profiles from {profile}")
        executor = make_executor()
        executor.add_node(node)
        never = Future()  # spins a whole slice per call, not one callback: ~3000 callbacks a second
        while rclpy.ok() and not stop.is_set():
            executor.spin_until_future_complete(never, timeout_sec=SLICE_S)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if callable(close):
                close()
            node.destroy_node()
        rclpy.try_shutdown()
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    if end_process:
        _end(0)
    return 0


def _end(code: int) -> None:
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
