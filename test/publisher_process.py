"""A test helper process: publish N Float64 topics at a fixed rate for a fixed count, reliably.

    python publisher_process.py TOPICS RATE COUNT

It waits until every publisher has a subscriber, publishes message i = 0..COUNT-1 on
each topic (data = i), waits until every subscriber has acknowledged every message
(reliable QoS), and prints the number published per topic and the seconds publishing took.
"""
from __future__ import annotations

import sys
import time

import rclpy
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64

QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.VOLATILE)


def main() -> None:
    topics, rate, count = int(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
    rclpy.init()
    node = rclpy.create_node("publisher_process")
    publishers = [node.create_publisher(Float64, f"/load/topic_{j}", QOS) for j in range(topics)]
    deadline = time.monotonic() + 20
    while any(p.get_subscription_count() == 0 for p in publishers) and time.monotonic() < deadline:
        time.sleep(0.05)
    start = time.monotonic()
    for i in range(count):
        target = start + i / rate
        delay = target - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        for publisher in publishers:
            publisher.publish(Float64(data=float(i)))
    elapsed = time.monotonic() - start
    if not all(p.wait_for_all_acked(Duration(seconds=60)) for p in publishers):
        print("publisher_process: not every message was acknowledged within 60 s", file=sys.stderr)
        sys.exit(1)
    print(count, f"{elapsed:.3f}", flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
