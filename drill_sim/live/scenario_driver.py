"""``drill_sim_scenario``: drive a live simulator through a scenario file, over its topics only.

It follows the simulator's /clock, publishes each scenario setpoint when simulated
time reaches it (the weight as a hook load W_s - W_o, as ``simulate`` does, or under the
drawworks as the autodriller's surface/wob_setpoint; the machines' on their topics once the
runtime parameters of the same entry have been set), listens to the bit, and prints the same
per-phase summary as ``drill_sim simulate`` when simulated time reaches ``--until``.
"""
from __future__ import annotations

import sys
import time

import numpy as np
import rclpy
from geometry_msgs.msg import TwistStamped, WrenchStamped
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Bool, Empty, Float64

from drill_sim.arguments import OneLineParser, say_error
from drill_sim.config import ConfigError, load_params, load_scenario
from drill_sim.formats import column_map, drive_from_log
from drill_sim.lifecycle import StopRequest, split_ros_args
from drill_sim.model.scenario import (
    BLOCK_VELOCITY,
    CHOICE_PARAMETERS,
    FLOW,
    MACHINE_SETPOINTS,
    ROP,
    SLIPS,
    ZERO_WOB,
    Scenario,
    choice_name,
)
from drill_sim.model.simulation import SAMPLE_DTYPE
from drill_sim.model.stepper import CUTTING, STICK, Stepper
from drill_sim.report import phase_summaries, summary_line
from drill_sim.topics import (
    BIT_TWIST,
    BIT_WRENCH,
    BLOCK_VELOCITY_SETPOINT,
    CLOCK,
    FLOW_RATE_SETPOINT,
    HOOK_LOAD_SETPOINT,
    ROP_SETPOINT,
    RPM_SETPOINT,
    SLIPS as SLIPS_TOPIC,
    WOB_SETPOINT,
    ZERO_WOB as ZERO_WOB_TOPIC,
)
from msg_adapters.ros import QOS

# The machines' setpoints as the node takes them: topic, message type, the message of a scenario's value.
MACHINE_MESSAGES = {
    BLOCK_VELOCITY: (BLOCK_VELOCITY_SETPOINT, Float64, lambda value: Float64(data=value)),
    ROP: (ROP_SETPOINT, Float64, lambda value: Float64(data=value)),
    FLOW: (FLOW_RATE_SETPOINT, Float64, lambda value: Float64(data=value)),
    SLIPS: (SLIPS_TOPIC, Bool, lambda value: Bool(data=value != 0.0)),
    ZERO_WOB: (ZERO_WOB_TOPIC, Empty, lambda value: Empty()),
}


class ScenarioDriver(Node):
    """Publishes a scenario's setpoints against the simulator's clock and keeps what the bit did."""

    def __init__(self, scenario: Scenario, submerged_weight: float, until: float, drawworks: bool = False) -> None:
        """``drawworks``: the weight is the autodriller's target (surface/wob_setpoint), not a hook load."""
        super().__init__("drill_sim_scenario")
        self.scenario = scenario
        self.submerged_weight = submerged_weight
        self.until = until
        self.rpm_publisher = self.create_publisher(Float64, RPM_SETPOINT.name, QOS)
        self.drawworks = drawworks
        self.hook_load_publisher = self.create_publisher(Float64, HOOK_LOAD_SETPOINT.name, QOS)
        self.wob_publisher = self.create_publisher(Float64, WOB_SETPOINT.name, QOS)
        self.weight_publisher = self.wob_publisher if drawworks else self.hook_load_publisher
        self.machine_publishers = {kind: self.create_publisher(kind_type, topic.name, QOS)
                                   for kind, (topic, kind_type, _) in MACHINE_MESSAGES.items()}
        self.sent_rpm = scenario.rpm.initial
        self.sent_weight = scenario.applied_weight.initial
        self.twist: dict[int, tuple[float, float]] = {}
        self.wrench: dict[int, tuple[float, float]] = {}
        self.done = False
        self.clock_seen = False
        # runtime parameters the scenario steps (the rock's, the controllers, the machines' limits) go through the
        # parameter service, the machines' setpoints on their topics
        self.steps = sorted(scenario.parameter_steps, key=lambda step: step[0])
        self.parameters = self.create_client(SetParameters, "drill_sim/set_parameters") if self.steps else None
        self.create_subscription(Clock, CLOCK.name, self._on_clock, QOS)
        self.create_subscription(TwistStamped, BIT_TWIST.name, self._on_twist, QOS)
        self.create_subscription(WrenchStamped, BIT_WRENCH.name, self._on_wrench, QOS)

    def _on_clock(self, msg: Clock) -> None:
        now = msg.clock.sec + msg.clock.nanosec * 1e-9
        self.clock_seen = True
        self.done = now >= self.until
        if not self.listened_to():
            # the simulator's /clock can reach us before our setpoints reach it (each pair of endpoints is matched
            # on its own): what went out now would be lost, so nothing goes out until it listens
            return
        due = []
        ready = self.parameters is None or self.parameters.service_is_ready()  # else a request could be lost
        while ready and self.steps and self.steps[0][0] <= now:
            due.append(self.steps.pop(0)[1:])
        if due:
            self._send(due)
        rpm = self.scenario.rpm(now)
        if rpm != self.sent_rpm:
            self.rpm_publisher.publish(Float64(data=rpm))
            self.sent_rpm = rpm
        weight = self.scenario.applied_weight(now)
        if weight != self.sent_weight:
            if self.drawworks:
                self.wob_publisher.publish(Float64(data=weight))
            else:
                self.hook_load_publisher.publish(Float64(data=self.submerged_weight - weight))
            self.sent_weight = weight

    def listened_to(self) -> bool:
        """Whether something subscribes to both the rpm setpoint and the weight's (the hook load or the WOB)."""
        return self.rpm_publisher.get_subscription_count() > 0 and self.weight_publisher.get_subscription_count() > 0

    def _send(self, steps: list[tuple[str, float]]) -> None:
        """The runtime parameters of these steps in one request, then, once the node has answered, the machines'
        setpoints (an entry that switches the autodriller and commands the block: the switch first)."""
        machines = [(name, value) for name, value in steps if name in MACHINE_SETPOINTS]
        parameters = [Parameter(name, value=choice_name(name, value) if name in CHOICE_PARAMETERS else value)
                      for name, value in steps if name not in MACHINE_SETPOINTS]

        def publish_machines(*_: object) -> None:
            for name, value in machines:
                self.machine_publishers[name].publish(MACHINE_MESSAGES[name][2](value))

        if not parameters:
            publish_machines()
            return
        request = SetParameters.Request(parameters=[parameter.to_parameter_msg() for parameter in parameters])
        self.parameters.call_async(request).add_done_callback(publish_machines)

    def _on_twist(self, msg: TwistStamped) -> None:
        self.twist[msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec] = (msg.twist.angular.z,
                                                                                  msg.twist.linear.z)

    def _on_wrench(self, msg: WrenchStamped) -> None:
        self.wrench[msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec] = (msg.wrench.force.z,
                                                                                   msg.wrench.torque.z)

    def samples(self) -> np.ndarray:
        """What the bit did, as SAMPLE_DTYPE rows (stick where the bit speed is exactly 0)."""
        stamps = sorted(set(self.twist) & set(self.wrench))
        rows = np.zeros(len(stamps), dtype=SAMPLE_DTYPE)
        if not stamps:
            return rows
        rows["time"] = np.array(stamps) / 1e9
        rows["angular_velocity"], rows["rate_of_penetration"] = np.array([self.twist[s] for s in stamps]).T
        rows["weight"], rows["torque"] = np.array([self.wrench[s] for s in stamps]).T
        rows["mode"] = np.where(rows["angular_velocity"] == 0.0, STICK, CUTTING)
        return rows


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    own, ros = split_ros_args(argv)
    ros_args = own
    parser = OneLineParser(prog="drill_sim_scenario", description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", help="YAML list of timed setpoints")
    parser.add_argument("--drive", metavar="LOG", help="a rig's time log (CSV or LAS) instead: its surface rpm and "
                                                       "hook load or WOB as the setpoints over time")
    parser.add_argument("--map", action="append", default=[], metavar="MNEMONIC=COLUMN",
                        help="which column of the --drive log is which channel, e.g. SRPM='Rotary RPM' (repeatable)")
    parser.add_argument("--params", action="append", default=[], metavar="FILE",
                        help="params file of the simulator (for W_s); repeatable, a later file wins")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    parser.add_argument("--until", type=float, default=None, metavar="S",
                        help="simulated time to stop at (default: 20 s after the last entry)")
    parser.add_argument("--wait", type=float, default=30.0, metavar="S",
                        help="give up when no /clock comes from the simulator within S wall seconds, or nothing "
                             "takes the setpoints within S s after it (default 30)")
    args = parser.parse_args(ros_args)
    try:
        params = load_params(args.params, args.set)
        stepper = Stepper(params)  # the simulator's W_s and initial setpoints
        submerged_weight = stepper.string.submerged_weight
        if (args.scenario is None) == (args.drive is None):
            raise ConfigError("give a scenario file or --drive LOG (one of them)")
        entries = (load_scenario(args.scenario, params, submerged_weight) if args.scenario
                   else drive_from_log(args.drive, params, submerged_weight, column_map(args.map)))
        scenario = stepper.scenario(entries)
    except ConfigError as error:
        say_error("drill_sim_scenario", error)
        return 2
    until = args.until if args.until is not None else scenario.end_time + 20.0
    stop = StopRequest(["drill_sim_scenario", *ros])
    driver = ScenarioDriver(scenario, submerged_weight, until, drawworks=params["hoist.model"] == "drawworks")
    status = 0
    try:
        executor = SingleThreadedExecutor()
        executor.add_node(driver)
        print(f"drill_sim_scenario: waiting for /clock from the simulator (at most {args.wait:g} s)", file=sys.stderr)
        stop.spin(executor, until=time.monotonic() + args.wait, done=lambda: driver.clock_seen)
        if driver.clock_seen:  # a clock alone may be a player's: the setpoints need a simulator that takes them
            stop.spin(executor, until=time.monotonic() + args.wait, done=driver.listened_to)
        if stop.requested:
            pass
        elif not driver.clock_seen:
            print(f"drill_sim_scenario: no /clock from a simulator within {args.wait:g} s (is drill_sim_node running, "
                  f"in this ROS_DOMAIN_ID and namespace?)", file=sys.stderr)
            status = 2
        elif not driver.listened_to():
            print(f"drill_sim_scenario: /clock came, but nothing took {driver.rpm_publisher.topic_name} and "
                  f"{driver.weight_publisher.topic_name} within {args.wait:g} s more (is the clock drill_sim_node's, "
                  f"not a player's?)", file=sys.stderr)
            status = 2
        else:
            stop.spin(executor, done=lambda: driver.done)
    except ExternalShutdownException:
        pass
    finally:
        rows = driver.samples()
        driver.destroy_node()
        rclpy.try_shutdown()
    if len(rows):
        radius = float(params["bit.radius"])
        phases = [] if args.drive else [entry.time for entry in scenario.entries]  # a log moves every row
        for line in phase_summaries(rows, phases, radius):
            print(line)
        print(summary_line(f"as seen over topics ({len(rows)} samples, surface {driver.sent_rpm:.0f} rpm at the end)",
                           rows, radius))
    return status


if __name__ == "__main__":
    sys.exit(main())
