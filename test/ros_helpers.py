"""Real processes and a real rclpy client for the tests that need ROS."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any, Callable

import rclpy
from helpers import cli_env, config, wait_until
from rcl_interfaces.srv import SetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

HERE = Path(__file__).resolve().parent
QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.VOLATILE)


def sim_time(clock: list[tuple[float, Any]]) -> float:
    """The simulated time (s) of the last message of a /clock subscription; 0 before the first."""
    return clock[-1][1].clock.sec + clock[-1][1].clock.nanosec * 1e-9 if clock else 0.0


class NodeProcess:
    """`drill_sim_node` as a subprocess with a params file, overrides and optional namespace."""

    def __init__(self, tmp_path: Path, *overrides: str, namespace: str = "", params: str = "default.yaml",
                 extra_ros_args: tuple[str, ...] = (), env: dict[str, str] | None = None,
                 prefix: tuple[str, ...] = ()) -> None:
        """``prefix``: a command that execs the node (``unshare`` around it, say), so that its pid is the node's."""
        args = [*prefix, "drill_sim_node", "--ros-args", "--params-file", str(config(params)), *extra_ros_args]
        for override in overrides:
            args += ["-p", override]
        if namespace:
            args += ["-r", f"__ns:={namespace}"]
        self.log_path = tmp_path / f"drill_sim_node-{time.monotonic_ns()}.log"
        self._log = self.log_path.open("w")
        self.process = subprocess.Popen(args, stdout=self._log, stderr=subprocess.STDOUT, env=cli_env(**(env or {})))

    def stop(self, signum: int = signal.SIGINT, timeout: float = 20.0) -> int:
        if self.process.poll() is None:
            self.process.send_signal(signum)
        try:
            code = self.process.wait(timeout=timeout)
        finally:
            if self.process.poll() is None:
                self.process.kill()
            self._log.close()
        return code

    @property
    def output(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text()

    def __enter__(self) -> "NodeProcess":
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


class ClockObserverProcess:
    """`clock_observer.py` as a subprocess: the /clock messages another process received, for tests
    that SIGKILL a peer (see that file for why not a Client)."""

    def __init__(self, tmp_path: Path, name: str) -> None:
        self.path = tmp_path / f"{name}_clock.txt"
        self._log = (tmp_path / f"{name}_clock.log").open("w")
        self.process = subprocess.Popen([sys.executable, str(HERE / "clock_observer.py"), str(self.path)],
                                        stdout=self._log, stderr=subprocess.STDOUT, env=cli_env())

    def received(self) -> list[tuple[float, int]]:
        """(monotonic receive time in s, stamp in ns) of each message written out so far."""
        text = self.path.read_text() if self.path.exists() else ""
        lines = text.split("\n")[:-1]  # the last piece is empty or a line still being written
        return [(int(received) * 1e-9, int(sec) * 1_000_000_000 + int(nanosec))
                for received, sec, nanosec in (line.split() for line in lines)]

    def wait_for(self, count: int, timeout: float) -> None:
        wait_until(lambda: len(self.received()) >= count or self.process.poll() is not None, timeout,
                   f"{count} /clock messages at the clock observer", 0.05)
        assert len(self.received()) >= count, f"the clock observer ended with fewer than {count} /clock messages"

    def stop(self) -> list[tuple[float, int]]:
        """Everything it received. Its exit status is not looked at: what it saw is flushed to the file
        before rclpy shuts down, and shutting down next to a SIGKILLed peer is not what is tested."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
        try:
            self.process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        self._log.close()
        return self.received()


class Client:
    """An rclpy node in the test process, spun in a background thread."""

    def __init__(self, name: str = "test_client", namespace: str = "") -> None:
        if not rclpy.ok():
            rclpy.init()
        self.node = rclpy.create_node(f"{name}_{os.getpid()}", namespace=namespace or None)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self._spinning = True
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while self._spinning:
            self.executor.spin_once(timeout_sec=0.05)

    def subscribe(self, topic: str, msg_type: Any) -> list[tuple[float, Any]]:
        """Messages received on ``topic`` as (monotonic receive time, message)."""
        received: list[tuple[float, Any]] = []
        self.node.create_subscription(msg_type, topic, lambda msg: received.append((time.monotonic(), msg)), QOS)
        return received

    def subscribe_received(self, topic: str, msg_type: Any) -> list[tuple[float, Any]]:
        """Messages as (DDS receive time in s, message): the arrival, without the executor's delay."""
        received: list[tuple[float, Any]] = []
        self.node.create_subscription(msg_type, topic,
                                      lambda msg, info: received.append((info["received_timestamp"] * 1e-9, msg)), QOS)
        return received

    def publisher(self, topic: str, msg_type: Any) -> Any:
        return self.node.create_publisher(msg_type, topic, QOS)

    def wait_for(self, condition: Callable[[], bool], timeout: float, what: str = "condition") -> None:
        wait_until(condition, timeout, what)

    def wait_for_node(self, name: str, timeout: float = 30.0) -> None:
        """Until a node of that name is in the graph (a process has started up and joined it)."""
        self.wait_for(lambda: name in self.node.get_node_names(), timeout, f"the node {name} in the graph")

    def wait_for_readers(self, topic: str, count: int = 1, timeout: float = 60.0) -> None:
        """Until ``topic`` has ``count`` subscriptions in the graph (e.g. a recorder has subscribed to it)."""
        self.wait_for(lambda: self.node.count_subscribers(topic) >= count, timeout, f"{count} reader(s) of {topic}")

    def wait_for_sim_time(self, clock: list[tuple[float, Any]], seconds: float, timeout: float) -> None:
        """Until ``clock`` (a /clock subscription of this client) has reached ``seconds`` of simulated time."""
        self.wait_for(lambda: sim_time(clock) >= seconds - 1e-9, timeout, f"t = {seconds:g} s on /clock")

    def wait_for_subscribers(self, publisher: Any, timeout: float = 10.0) -> None:
        self.wait_for(lambda: publisher.get_subscription_count() > 0, timeout, f"a subscriber of {publisher.topic_name}")

    def call(self, srv_type: Any, name: str, request: Any, timeout: float = 10.0) -> Any:
        client = self.node.create_client(srv_type, name)
        assert client.wait_for_service(timeout_sec=timeout), f"service {name} not available"
        future = client.call_async(request)
        self.wait_for(future.done, timeout, f"the answer of {name}")
        return future.result()

    def set_parameter(self, node_name: str, name: str, value: Any) -> Any:
        request = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
        response = self.call(SetParameters, f"{node_name}/set_parameters", request)
        return response.results[0]

    def close(self) -> None:
        """Stop the spinning thread first, then tear down from this one: destroying a node while another
        thread spins it can segfault (ros2/rclpy#663, worked around the same way in #674); it crashed a
        fresh-clone run of the suite in Client.close once."""
        self._spinning = False
        self._thread.join()
        self.executor.remove_node(self.node)
        self.node.destroy_node()
        self.executor.shutdown()


def free_port() -> int:
    """A TCP port of this machine nobody listens on now."""
    import socket

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


class Bridge:
    """A protocol bridge (``drill_sim_opcua``, ``drill_sim_wits``) as a subprocess on a port of its own."""

    def __init__(self, tmp_path: Path, *args: str, executable: str = "drill_sim_opcua") -> None:
        self.port = free_port()
        self.log = (tmp_path / f"{executable}-{self.port}.log").open("w")
        self.process = subprocess.Popen([executable, "--port", str(self.port), *args], stdout=self.log,
                                        stderr=subprocess.STDOUT, env=cli_env())

    def stop(self) -> int:
        self.process.send_signal(signal.SIGINT)
        try:
            return self.process.wait(timeout=20)
        finally:
            if self.process.poll() is None:
                self.process.kill()
            self.log.close()
