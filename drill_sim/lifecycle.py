"""Ctrl-C and SIGTERM for the ROS executables: a flag, checked between executor iterations.

Raising from a signal handler could land inside one of rclpy's C++ calls (taking a
message, converting it) and come out as an unrelated RuntimeError; a flag cannot.
"""
from __future__ import annotations

import asyncio
import os
import signal
import threading
import time
from collections.abc import Awaitable, Callable

import rclpy
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

SPIN_TIMEOUT = 0.05  # s: the longest a stop request waits for the executor to notice it


class StopRequest:
    """Set by SIGINT or SIGTERM once rclpy is initialised with our handlers instead of its own."""

    def __init__(self, args: list[str] | None = None) -> None:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        self.requested = False
        signal.signal(signal.SIGINT, self._request)
        signal.signal(signal.SIGTERM, self._request)

    def _request(self, signum: int, frame: object) -> None:
        self.requested = True

    def wake(self, node: Node) -> None:
        """Let a stop request end the executor's wait at once, so that an idle executor need not wake up
        to look for it: the signal's byte on Python's wakeup fd makes a thread of ours trigger a guard
        condition of ``node`` (the flag itself is set only when the main thread runs Python again)."""
        guard = node.create_guard_condition(lambda: None)
        reader, writer = os.pipe()
        os.set_blocking(writer, False)
        signal.set_wakeup_fd(writer)

        def watch() -> None:
            while os.read(reader, 64):
                try:
                    guard.trigger()
                except Exception:  # the node is already gone: nothing left to wake
                    return

        threading.Thread(target=watch, name="stop-watch", daemon=True).start()

    def spin(self, executor: Executor, until: float | None = None, done=lambda: False,
             period: float = SPIN_TIMEOUT) -> None:
        """Spin until a stop request, ``done()``, or the monotonic time ``until``, looking every ``period`` s
        when nothing arrives (a callback ends the wait at once; only the stop flag waits for it)."""
        while not self.requested and not done() and (until is None or time.monotonic() < until):
            executor.spin_once(timeout_sec=period)


def split_ros_args(argv: list[str]) -> tuple[list[str], list[str]]:
    """(our own arguments, the ``--ros-args ...`` part); rclpy would take ``old:=new`` for a remap rule."""
    if "--ros-args" in argv:
        index = argv.index("--ros-args")
        return argv[:index], argv[index:]
    return argv, []


def serve_beside_ros(node: Node, serve: Callable[[], Awaitable[int]]) -> int:
    """Run the asyncio server ``serve`` in this thread and ``node``'s executor in a thread beside it, until
    ``serve`` returns (its status), then stop both and shut rclpy down: the bridges' shape (OPC UA, WITS0), whose
    protocol servers are asyncio and whose ROS half is rclpy. An OSError out of ``serve`` (a port in use) is left
    to the caller, which says it in one line."""
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    finished = threading.Event()

    def spin() -> None:
        while not finished.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)

    spinning = threading.Thread(target=spin, name=f"{node.get_name()}_ros")
    spinning.start()
    try:
        return asyncio.run(serve())
    except KeyboardInterrupt:
        return 0
    finally:
        finished.set()
        spinning.join(timeout=5.0)
        executor.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown()
