"""A test helper process: log every /clock message with the moment it arrived, until SIGINT.

    python clock_observer.py OUT

Each line of OUT is ``RECEIVED_MONOTONIC_NS SEC NANOSEC``; CLOCK_MONOTONIC is one clock for every
process on the machine, so a test compares these times with its own ``time.monotonic()``. The kill
tests watch through this process rather than a node of their own: a node matched to a SIGKILLed
peer crashed in destroy_node once, and a node left undestroyed kept its /clock subscription (and
its load) for the rest of the suite.
"""
from __future__ import annotations

import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.VOLATILE)
FLUSH_PERIOD = 0.05  # s: how stale the file may be for a test polling it


class ClockObserver(Node):
    def __init__(self, out) -> None:
        super().__init__("clock_observer")
        self._out = out
        self.create_subscription(Clock, "/clock", self._on_clock, QOS)
        self.create_timer(FLUSH_PERIOD, out.flush)

    def _on_clock(self, msg: Clock) -> None:
        self._out.write(f"{time.monotonic_ns()} {msg.clock.sec} {msg.clock.nanosec}\n")


def main() -> None:
    with open(sys.argv[1], "w") as out:
        rclpy.init()
        try:
            rclpy.spin(ClockObserver(out))
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        finally:
            out.flush()
            rclpy.try_shutdown()


if __name__ == "__main__":
    main()
