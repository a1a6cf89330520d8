"""The floor under the node's CPU: a bare rclpy process that publishes the node's 18 serialized sample
messages at 100 Hz on the node's topics with the node's QoS, and does nothing else (no model, no
executor, no services). bench/node_timing.py runs it beside the same subscriber as the node.

    .venv/bin/python bench/bare_loop.py
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import rclpy
from rclpy.signals import SignalHandlerOptions

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from drill_sim.config import load_params  # noqa: E402
from drill_sim.model.simulation import SAMPLE_DTYPE, Simulation  # noqa: E402
from drill_sim.topics import SAMPLE_TOPICS  # noqa: E402
from msg_adapters.cdr import SampleEncoder  # noqa: E402
from msg_adapters.ros import QOS, message_class  # noqa: E402

RATE = 100.0  # messages per topic per second of wall time: the node at real-time factor 1


def main() -> None:
    samples = Simulation(load_params(ROOT / "config" / "default.yaml")).run(100)
    messages = list(SampleEncoder(SAMPLE_DTYPE.names).messages(samples))  # 100 samples' serialized messages
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)  # Ctrl-C is a KeyboardInterrupt here
    node = rclpy.create_node("bare_loop")
    publishers = [node.create_publisher(message_class(t.msgtype), t.name, QOS) for t in SAMPLE_TOPICS]
    start = time.monotonic()
    try:
        for tick in range(10 ** 9):
            delay = start + tick / RATE - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            for publisher, data in zip(publishers, messages[tick % len(messages)]):
                publisher.publish(data)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
