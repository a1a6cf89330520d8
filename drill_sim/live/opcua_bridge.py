"""``drill_sim_opcua``: the simulator over OPC UA with D-WIS semantics (docs/opcua.md).

    drill_sim_opcua [--host 127.0.0.1] [--port 48030] [--certificate F --private-key F] [--topics T ...]

A node that joins the ROS graph, as ``drill_sim_foxglove`` does, and serves the simulator to drilling-automation
software the way a rig's control system does: the D-WIS blackboard's ``Objects/DDHubServer`` (namespace index 2)
answers SPARQL over drill_sim's manifest (rdflib), each signal is a provider variable with its validity and a UTC
source timestamp, and the OpenLab ADCS machine interface grants control of hoisting, rotation and circulation to
a client that keeps its heartbeat going; a silent heartbeat drops the grant and brings the machine to its safe
state. The OPC UA server (asyncua) runs in this process's asyncio loop, rclpy's executor in a thread beside it.
"""
from __future__ import annotations

import asyncio
import ipaddress
import json
import math
import socket
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import rclpy
from asyncua import Server, ua
from asyncua.crypto.permission_rules import User, UserRole
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile
from std_msgs.msg import Empty, Float64

from drill_sim.arguments import OneLineParser, say_error
from drill_sim.config import ConfigError
from drill_sim.lifecycle import StopRequest, serve_beside_ros, split_ros_args
from drill_sim.live.blackboard import Blackboard, BlackboardError
from drill_sim.live.manifest import (
    DATA_POINTS,
    DICTIONARIES,
    MEASUREMENTS,
    RPM_TO_RAD_S,
    SETPOINTS,
    VARIABLES,
    L_MIN_TO_M3_S,
    Signal,
    manifest,
)
from drill_sim.model.scenario import BLOCK_VELOCITY, FLOW, RPM, SetpointError, check_machine_setpoint, check_setpoint
from drill_sim.model.parameters import defaults
from drill_sim.topics import (
    BLOCK_VELOCITY_SETPOINT,
    DIAGNOSTICS,
    FLOW_RATE,
    FLOW_RATE_SETPOINT,
    RPM_SETPOINT,
    MEASURED_PREFIX,
    ZERO_WOB,
    measured_topic,
)
from msg_adapters.ros import QOS, diagnostics

IN_SIGNALS = "http://ddhub.no/LowLevelInterfaceInSignals/Variables/"
OUT_SIGNALS = "http://ddhub.no/LowLevelInterfaceOutSignals/Variables/"
HEARTBEAT_PERIOD = 0.05   # s: the out-heartbeats advance this often
DEFAULT_REFRESH_DELAY = 1.0  # s: MaxRefreshDelayXHeartbeat until a client writes one
IBOP_SPEED = 0.1  # of the IBOP's travel a second, as the demonstrator opens and closes it
TRUTH_EVERY = 10  # of the model's samples on a truth topic (bit depth, ROP, ...), the bridge serves one in this many
READER_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=QOS.reliability,
                        durability=QOS.durability)
BOOLEAN, DOUBLE, INT16 = ua.VariantType.Boolean, ua.VariantType.Double, ua.VariantType.Int16

# The OpenLab ADCS demonstrator's LowLevelInterfaceInSignals, each with its type there (heartbeats are C# shorts),
# by the machine whose grant guards it (docs/opcua.md says what each does here).
IN_SIGNAL_TYPES: dict[str, tuple[tuple[str, ua.VariantType], ...]] = {
    "Hoisting": (("RequestControlHoisting", BOOLEAN), ("RequestedHoistingSpeed", DOUBLE),
                 ("RequestedHoistingAccelerationLimit", DOUBLE), ("RequestedZeroWOB", BOOLEAN),
                 ("HoistingHeartBeat", INT16), ("MaxRefreshDelayHoistingHeartbeat", DOUBLE),
                 ("HoistingSMMDelay", DOUBLE), ("HoistingSMMAccelerationLimit", DOUBLE),
                 ("HoistingSMMVelocityLimit", DOUBLE), ("HoistingSMMDisplacementRequest", DOUBLE)),
    "Rotation": (("RequestControlRotation", BOOLEAN), ("RequestedRotationSpeed", DOUBLE),
                 ("RequestedRotationAccelerationLimit", DOUBLE), ("RequestedMaxTorqueLimit", DOUBLE),
                 ("RequestedZeroTorque", BOOLEAN), ("RotationHeartBeat", INT16),
                 ("MaxRefreshDelayRotationHeartbeat", DOUBLE), ("RotationSMMDelay", DOUBLE),
                 ("RotationSMMAccelerationLimit", DOUBLE), ("RotationSMMSpeedRequest", DOUBLE)),
    "Circulation": (("RequestControlCirculation", BOOLEAN), ("RequestedCirculationFlowRate", DOUBLE),
                    ("RequestedCirculationAccelerationLimit", DOUBLE), ("RequestedOpenIBOP", BOOLEAN),
                    ("CirculationHeartBeat", INT16), ("MaxRefreshDelayCirculationHeartbeat", DOUBLE),
                    ("CirculationSMMDelay", DOUBLE), ("CirculationSMMAccelerationLimit", DOUBLE),
                    ("CirculationSMMSpeedRequest", DOUBLE)),
}
# Its LowLevelInterfaceOutSignals with their types; UNSUPPORTED are those of parts drill_sim does not model (tool
# joints, elevation alarms, the message channel): there with their type, their status UncertainInitialValue.
OUT_SIGNAL_TYPES: tuple[tuple[str, ua.VariantType], ...] = (
    ("HoistingControlGranted", BOOLEAN), ("ActualHoistingSpeedSetPoint", DOUBLE),
    ("ActualHoistingSpeedMeasured", DOUBLE), ("MeasuredHookload", DOUBLE), ("MeasuredSWOB", DOUBLE),
    ("SWOBTaring", BOOLEAN), ("ToolJoint1Elevation", DOUBLE), ("ToolJoint2Elevation", DOUBLE),
    ("ToolJoint3Elevation", DOUBLE), ("ToolJoint4Elevation", DOUBLE), ("ToolJoint1AtMaxDrillElevation", DOUBLE),
    ("TooLowElevationAlarm", BOOLEAN), ("TooHighElevationAlarm", BOOLEAN), ("HoistingHeartBeat", INT16),
    ("MaxHoistingRefreshDelay", DOUBLE),
    ("RotationControlGranted", BOOLEAN), ("RotationSystemConnected", BOOLEAN),
    ("ActualRotationSpeedSetPoint", DOUBLE), ("ActualRotationSpeedMeasured", DOUBLE),
    ("MeasuredRotationTorque", DOUBLE), ("ActualMaxRotationTorqueLimit", DOUBLE), ("ZeroTorqueInProgress", BOOLEAN),
    ("RotationHeartBeat", INT16), ("MaxRotationRefreshDelay", DOUBLE),
    ("CirculationControlGranted", BOOLEAN), ("ActualCirculationSpeedSetPoint", DOUBLE),
    ("ActualCirculationSpeedMeasured", DOUBLE), ("MeasuredStandPipePressure", DOUBLE),
    ("OpeniBOPCommand", BOOLEAN), ("OpeniBOPStatus", DOUBLE), ("CirculationHeartBeat", INT16),
    ("MaxCirculationRefreshDelay", DOUBLE),
    ("SlipsControlGranted", BOOLEAN), ("ActualSlipsState", BOOLEAN), ("SlipsHeartBeat", INT16),
    ("MaxSlipsRefreshDelay", DOUBLE),
    ("RequestedMessageAccepted", BOOLEAN), ("MaxMessageLength", ua.VariantType.UInt32), ("FixedMessage", BOOLEAN),
    ("TextFieldSeparator", ua.VariantType.UInt16), ("MessageHeartBeat", INT16), ("MaxMessageRefreshDelay", DOUBLE),
)
UNSUPPORTED = frozenset(("ToolJoint1Elevation", "ToolJoint2Elevation", "ToolJoint3Elevation", "ToolJoint4Elevation",
                         "ToolJoint1AtMaxDrillElevation", "TooLowElevationAlarm", "TooHighElevationAlarm",
                         "RequestedMessageAccepted", "MaxMessageLength", "FixedMessage", "TextFieldSeparator",
                         "MaxMessageRefreshDelay"))
HEARTBEATS = ("Hoisting", "Rotation", "Circulation", "Slips", "Message")  # the out-heartbeats that advance
START_VALUES = {"MaxRefreshDelay": DEFAULT_REFRESH_DELAY, "TextFieldSeparator": ord(";")}


def start_value(name: str, kind: ua.VariantType) -> Any:
    """What a signal reads before anything is written: False, 0, or its default refresh delay."""
    for prefix, value in START_VALUES.items():
        if name.startswith(prefix):
            return value
    return False if kind == BOOLEAN else 0.0 if kind in (DOUBLE, ua.VariantType.Float) else 0


@dataclass
class Machine:
    """One machine of the ADCS interface and what drives it: its speed's setpoint topic and unit, the parameter
    its acceleration limit sets, and whether its safe state is a stop (hoisting, rotation) or a hold (pumps)."""

    name: str            # Hoisting, Rotation, Circulation
    speed: str           # the in-signal of its speed
    topic: str           # the node's setpoint topic
    kind: str            # the setpoint's kind (check_setpoint / check_machine_setpoint)
    to_topic: float      # topic unit per SI unit of the speed
    limit_parameter: str
    limit_to_parameter: float  # parameter unit per SI unit of the acceleration limit
    measured: str        # the topic of ActualXSpeedMeasured
    measured_to_si: float
    stops: bool
    granted: bool = False
    owner: str | None = None  # the session the grant belongs to
    tripped: bool = False     # the watchdog took the grant, and nobody has been granted it since
    heartbeat: int | None = None
    heartbeat_at: float = 0.0
    limit: float = math.nan
    setpoint: float = 0.0
    trips: int = 0

    @property
    def in_signals(self) -> set[str]:
        """Its in-signals' keys (in.X), the ones its grant's session alone may write."""
        return {f"in.{name}" for name, _ in IN_SIGNAL_TYPES[self.name]}

    @property
    def setpoint_signal(self) -> str:
        """The key of the D-WIS set-point that recommends its speed."""
        return next(s.node_id for s in SETPOINTS if s.recommendation_for == f"{self.name}ControlSystem")


def machines() -> list[Machine]:
    return [
        Machine("Hoisting", "RequestedHoistingSpeed", BLOCK_VELOCITY_SETPOINT.name, BLOCK_VELOCITY, 1.0,
                "hoist.max_acceleration", 1.0, measured_topic("block_velocity").name, 1.0, True),
        Machine("Rotation", "RequestedRotationSpeed", RPM_SETPOINT.name, RPM, 1.0 / RPM_TO_RAD_S,
                "top_drive.max_acceleration", 1.0, measured_topic("rpm").name, RPM_TO_RAD_S, True),
        Machine("Circulation", "RequestedCirculationFlowRate", FLOW_RATE_SETPOINT.name, FLOW, 1.0 / L_MIN_TO_M3_S,
                "pumps.max_acceleration", 1.0 / L_MIN_TO_M3_S, FLOW_RATE.name, L_MIN_TO_M3_S, False),
    ]


# Out-signals read from topics: name -> (topic, factor to SI)
MEASURED_OUT = {"MeasuredHookload": (measured_topic("hook_load").name, 1.0),
                "MeasuredSWOB": (measured_topic("wob").name, 1.0),
                "MeasuredRotationTorque": (measured_topic("torque").name, 1.0),
                "MeasuredStandPipePressure": (measured_topic("standpipe_pressure").name, 1.0)}


class RosSide(Node):
    """The bridge's ROS half: the signals' topics in, the setpoints and parameter changes out."""

    def __init__(self, deliver: Callable[[str, float], None], measurements: Sequence[Signal] = MEASUREMENTS) -> None:
        super().__init__("drill_sim_opcua")
        self.deliver = deliver
        readers: dict[str, list[tuple[str, float]]] = {}  # topic -> the variables it feeds, with the factor to SI
        for signal in measurements:
            readers.setdefault(signal.topic.name, []).append((signal.node_id, signal.to_si))
        for name, (topic, factor) in MEASURED_OUT.items():
            readers.setdefault(topic, []).append((f"out.{name}", factor))
        for machine in machines():
            readers.setdefault(machine.measured, []).append((f"out.Actual{machine.name}SpeedMeasured",
                                                             machine.measured_to_si))
        # the sensors' read-outs as they come; the model's values (100 a simulated second) one in TRUTH_EVERY, the
        # rate a rig's control system serves them at
        self.readers = [self.create_subscription(Float64, topic, self._reader(fed, 1 if topic.startswith(
            MEASURED_PREFIX) else TRUTH_EVERY), READER_QOS) for topic, fed in readers.items()]
        self.create_subscription(DiagnosticArray, DIAGNOSTICS.name, self._on_diagnostics, QOS)
        self.publishers_by_topic = {topic: self.create_publisher(Float64, topic, QOS) for topic in
                                    (RPM_SETPOINT.name, BLOCK_VELOCITY_SETPOINT.name, FLOW_RATE_SETPOINT.name)}
        self.zero_wob = self.create_publisher(Empty, ZERO_WOB.name, QOS)
        self.parameters = self.create_client(SetParameters, "drill_sim/set_parameters")
        self.diagnostics_publisher = self.create_publisher(DiagnosticArray, DIAGNOSTICS.name, QOS)

    def _reader(self, fed: list[tuple[str, float]], every: int) -> Callable[[Float64], None]:
        count = [0]

        def callback(msg: Float64) -> None:
            count[0] += 1
            if count[0] % every:
                return
            for key, factor in fed:
                self.deliver(key, msg.data * factor)
        return callback

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.startswith("drill_sim: simulator"):
                values = {value.key: value.value for value in status.values}
                self.deliver("out.RotationSystemConnected", 1.0)  # the simulator's drive is there
                if "slips" in values:
                    self.deliver("out.ActualSlipsState", 1.0 if values["slips"] == "True" else 0.0)

    def publish(self, topic: str, value: float) -> None:
        self.publishers_by_topic[topic].publish(Float64(data=value))

    def set_parameter(self, name: str, value: float, then: Callable[[], None]) -> None:
        """A runtime parameter of the simulator, then ``then`` once it answered (at once if it is not there)."""
        if not self.parameters.service_is_ready():
            then()
            return
        request = SetParameters.Request(parameters=[ParameterMsg(name=name, value=ParameterValue(
            type=ParameterType.PARAMETER_DOUBLE, double_value=float(value)))])
        self.parameters.call_async(request).add_done_callback(lambda _: then())


@dataclass
class Counts:
    refused: dict[str, int] = field(default_factory=dict)  # in-signal or set-point -> writes refused
    watchdog_trips: int = 0
    ignored_speeds: int = 0  # a speed written without its acceleration limit
    foreign_writes: int = 0  # writes to a machine's in-signals from a session other than the one it is granted to
    ungranted_writes: int = 0  # a speed or a D-WIS set-point for a machine the watchdog took, or not granted to it
    unsupported_requests: int = 0  # RequestedZeroTorque: drill_sim's torque reading has no tare
    refused_calls: int = 0  # blackboard method calls refused (bad JSON or SPARQL)


class SessionUsers:
    """asyncua's user manager, one User per session, each with a name of its own: a machine's grant belongs to
    the session that asked for it (another session's writes to its in-signals are refused; a client that
    reconnects is a new session and asks again)."""

    def __init__(self) -> None:
        self.sessions = 0

    def get_user(self, iserver: Any, username: str | None = None, password: str | None = None,
                 certificate: Any = None) -> User:
        self.sessions += 1
        return User(role=UserRole.User, name=f"session {self.sessions}")


class OpcUaBridge:
    """The OPC UA half: the address space, the blackboard's methods, the ADCS logic."""

    def __init__(self, host: str, port: int, certificate: Path | None, private_key: Path | None,
                 measurements: Sequence[Signal] = MEASUREMENTS) -> None:
        self.url = f"opc.tcp://{host}:{port}/"
        self.certificate, self.private_key = certificate, private_key
        self.server = Server(user_manager=SessionUsers())
        self.measurements = tuple(measurements)
        self.blackboard = Blackboard(manifest((*self.measurements, *SETPOINTS)))
        self.namespaces: dict[str, int] = {}
        self.variables: dict[str, ua.NodeId] = {}   # key -> node id ("drill_sim.X", "out.X", "in.X")
        self.types: dict[str, ua.VariantType] = {}  # key -> its OPC UA type
        self.validity: dict[str, ua.NodeId] = {}
        self.machines = machines()
        self.counts = Counts()
        self.ros: RosSide | None = None
        self.loop: asyncio.AbstractEventLoop | None = None
        self.limits = defaults()
        self.in_values: dict[str, Any] = {}
        self.writable: set[ua.NodeId] = set()
        self.hub: Any = None
        self._pending: list[tuple[str, float, datetime]] = []  # every value delivered, in order, none coalesced
        self._ready = asyncio.Event()  # bound to no loop until first awaited (Python >= 3.10)

    # --- the address space ------------------------------------------------------------------
    async def start(self) -> None:
        server = self.server
        await server.init()
        server.set_endpoint(self.url)
        server.set_server_name("drill_sim")
        if self.certificate is not None:
            await server.load_certificate(str(self.certificate))
            await server.load_private_key(str(self.private_key))
            server.set_security_policy([ua.SecurityPolicyType.Basic256Sha256_SignAndEncrypt])
            server.set_identity_tokens([ua.X509IdentityToken, ua.UserNameIdentityToken])
        else:
            server.set_security_policy([ua.SecurityPolicyType.NoSecurity])
            server.set_identity_tokens([ua.AnonymousIdentityToken])
        dictionaries = await self._namespace(DICTIONARIES)
        assert dictionaries == 2, dictionaries
        variables = await self._namespace(VARIABLES)
        await self._namespace(str(DATA_POINTS))
        inputs, outputs = await self._namespace(IN_SIGNALS), await self._namespace(OUT_SIGNALS)
        objects = server.nodes.objects
        self.hub = hub = await objects.add_object(ua.NodeId("DDHubServer", dictionaries),
                                                  ua.QualifiedName("DDHubServer", dictionaries))
        for name, method, outs in (("Inject", self._inject, 1), ("Resolve", self._resolve, 1),
                                   ("RegisterQuery", self._register_query, 2),
                                   ("UnregisterQuery", self._unregister_query, 1),
                                   ("ResolveQuery", self._resolve_query, 1), ("GetResources", self._get_resources, 1)):
            await hub.add_method(ua.NodeId(name, dictionaries), ua.QualifiedName(name, dictionaries),
                                 self._method(name, method), [_string_array("input")],
                                 [_string(f"output{i}") for i in range(outs)])
        folder = await objects.add_folder(ua.NodeId("drill_sim", variables), ua.QualifiedName("drill_sim", variables))
        for signal in (*self.measurements, *SETPOINTS):
            await self._variable(folder, variables, signal.node_id, signal.id, 0.0, DOUBLE, signal.setpoint,
                                 signal.node_id)
            if not signal.setpoint:  # no read-out yet: OPC UA's status for that, not a good 0.0 a client would take
                await self._status(signal.node_id, ua.StatusCodes.BadWaitingForInitialData)
            valid = await folder.add_variable(ua.NodeId(f"{signal.node_id}_validitySignal", variables),
                                              ua.QualifiedName(f"{signal.id}_validitySignal", variables), False)
            self.validity[signal.node_id] = valid.nodeid
        in_folder = await objects.add_folder(ua.NodeId("LowLevelInterfaceInSignals", inputs),
                                             ua.QualifiedName("LowLevelInterfaceInSignals", inputs))
        out_folder = await objects.add_folder(ua.NodeId("LowLevelInterfaceOutSignals", outputs),
                                              ua.QualifiedName("LowLevelInterfaceOutSignals", outputs))
        for name, kind in (signal for machine in self.machines for signal in IN_SIGNAL_TYPES[machine.name]):
            await self._variable(in_folder, inputs, f"LowLevelInterfaceInSignals.{name}", name,
                                 start_value(name, kind), kind, True, f"in.{name}")
        for name, kind in OUT_SIGNAL_TYPES:
            value = float(self.limits["top_drive.max_torque"]) if name == "ActualMaxRotationTorqueLimit" else \
                start_value(name, kind)
            await self._variable(out_folder, outputs, f"LowLevelInterfaceOutSignals.{name}", name, value, kind,
                                 False, f"out.{name}")
            if name in UNSUPPORTED:
                await self._status(f"out.{name}", ua.StatusCodes.UncertainInitialValue)
        self._guard_writes()
        await server.start()

    async def _namespace(self, uri: str) -> int:
        if uri not in self.namespaces:
            self.namespaces[uri] = await self.server.register_namespace(uri)
        return self.namespaces[uri]

    async def _variable(self, folder: Any, namespace: int, node_id: str, browse: str, value: Any,
                        kind: ua.VariantType, writable: bool, key: str) -> None:
        node = await folder.add_variable(ua.NodeId(node_id, namespace), ua.QualifiedName(browse, namespace),
                                         ua.Variant(value, kind))
        if writable:
            await node.set_writable()
            self.writable.add(node.nodeid)
        self.variables[key], self.types[key] = node.nodeid, kind
        if key.startswith("in."):
            self.in_values[key] = value

    async def _status(self, key: str, code: int) -> None:
        await self.server.write_attribute_value(self.variables[key], ua.DataValue(
            ua.Variant(start_value(key, self.types[key]), self.types[key]), StatusCode=ua.StatusCode(code)))

    def _method(self, name: str, method: Callable[[list[str]], Any]) -> Callable[..., Any]:
        """A blackboard method as asyncua calls it: its String[] (none for GetResources) in, its Strings out; a
        request it cannot answer is BadInvalidArgument (counted, and logged in one line), never an empty answer."""
        async def call(parent: ua.NodeId, *arguments: Any) -> Any:
            argument = arguments[0] if arguments else None
            items = argument.Value if isinstance(argument, ua.Variant) else argument
            try:
                outputs = await method([str(item) for item in (items or [])])
            except BlackboardError as error:
                self.counts.refused_calls += 1
                if self.ros is not None:
                    self.ros.get_logger().warning(f"{name}: {error}")
                return ua.StatusCode(ua.StatusCodes.BadInvalidArgument)
            return [ua.Variant(output, ua.VariantType.String) for output in outputs]
        return call

    # --- the blackboard's methods: String[] in, the DTOs' JSON out ------------------------------------------
    @staticmethod
    def _one(items: list[str], what: str) -> str:
        if len(items) != 1:
            raise BlackboardError(f"expected one {what}, got {len(items)}")
        return items[0]

    async def _resolve_query(self, items: list[str]) -> list[str]:
        return [json.dumps(self.blackboard.resolve_query(self._one(items, "SPARQL query")))]

    async def _register_query(self, items: list[str]) -> list[str]:
        """The initial diff and the registration's node; later diffs are written to the diff's QueryResultID."""
        sparql = self._one(items, "SPARQL query")
        query_id, diff = self.blackboard.register_query(sparql, lambda q: f"ns=2;s=QueryResults.{q}")
        dictionaries = self.namespaces[DICTIONARIES]
        result = await self.hub.add_variable(ua.NodeId(f"QueryResults.{query_id}", dictionaries),
                                             ua.QualifiedName(f"QueryResults.{query_id}", dictionaries),
                                             ua.Variant("null", ua.VariantType.String))
        self.variables[f"query.{query_id}"], self.types[f"query.{query_id}"] = result.nodeid, ua.VariantType.String
        await self.hub.add_object(ua.NodeId(f"Queries.{query_id}", dictionaries),
                                  ua.QualifiedName(f"Queries.{query_id}", dictionaries))
        return [json.dumps(diff), f"ns={dictionaries};s=Queries.{query_id}"]

    async def _unregister_query(self, items: list[str]) -> list[str]:
        return [json.dumps(self.blackboard.unregister_query(self._one(items, "query id")))]

    async def _resolve(self, items: list[str]) -> list[str]:
        return [json.dumps(self.blackboard.resolve_acquisition(self._one(items, "acquisition file"),
                                                               self._index))]

    async def _get_resources(self, items: list[str]) -> list[str]:
        return [json.dumps(self.blackboard.resources())]

    async def _inject(self, items: list[str]) -> list[str]:
        """A client's manifest: its namespaces registered, its provided variables created (writable), and every
        registered query whose rows it changed notified on its QueryResultID."""
        injection = self.blackboard.inject(self._one(items, "manifest"))
        await self._namespace(injection.nodes_namespace)
        index = await self._namespace(injection.variables_namespace)
        folder = await self.server.nodes.objects.add_folder(ua.NodeId(injection.variables_namespace, index),
                                                            ua.QualifiedName(injection.variables_namespace, index))
        for variable in injection.variables:
            kind = getattr(ua.VariantType, variable.data_type)
            await self._variable(folder, index, variable.identifier, variable.identifier,
                                 _initial(variable.initial, kind), kind, True, f"injected.{variable.identifier}")
        for node_id, diff in self.blackboard.changed_queries():
            await self.server.write_attribute_value(ua.NodeId.from_string(node_id), ua.DataValue(
                ua.Variant(diff, ua.VariantType.String), SourceTimestamp=datetime.now(timezone.utc)))
        return [json.dumps(injection.result(self._index))]

    def _index(self, namespace: str) -> int:
        if namespace not in self.namespaces:
            raise BlackboardError(f"{namespace}: not a namespace of this server")
        return self.namespaces[namespace]

    # --- values from ROS ---------------------------------------------------------------------------
    def deliver(self, key: str, value: float) -> None:
        """From rclpy's thread: a new value for a variable, queued for the server's loop. Every read-out is
        written, each with its own source timestamp, so that a client asking for StatusValueTimestamp changes
        (OPC UA's trigger for "every sample") is notified of each one, even two that came between its writes."""
        loop = self.loop
        if loop is not None and not loop.is_closed():
            try:
                loop.call_soon_threadsafe(self._queue, key, value, datetime.now(timezone.utc))
            except RuntimeError:  # the loop closed meanwhile: the bridge is stopping
                pass

    def _queue(self, key: str, value: float, stamp: datetime) -> None:
        """In the server's loop: onto the list write_values takes next (bound here, not in rclpy's thread, where
        the list taken meanwhile would swallow it)."""
        self._pending.append((key, value, stamp))
        self._ready.set()

    async def write_values(self) -> None:
        while True:
            await self._ready.wait()
            self._ready.clear()
            pending, self._pending = self._pending, []
            for key, value, stamp in pending:
                if key not in self.variables:
                    continue
                await self._set(key, value, stamp)
                if key in self.validity:
                    await self.server.write_attribute_value(self.validity[key], ua.DataValue(
                        ua.Variant(math.isfinite(value), ua.VariantType.Boolean), SourceTimestamp=stamp))

    async def _set(self, key: str, value: Any, stamp: datetime | None = None) -> None:
        """A variable's new value, as its type (a heartbeat's Int16, a flag's Boolean, a Double)."""
        kind = self.types[key]
        typed = bool(value) if kind == BOOLEAN else float(value) if kind == DOUBLE else int(value)
        await self.server.write_attribute_value(self.variables[key], ua.DataValue(
            ua.Variant(typed, kind), SourceTimestamp=stamp or datetime.now(timezone.utc),
            ServerTimestamp=datetime.now(timezone.utc)))
        if key.startswith("in."):
            self.in_values[key] = typed

    # --- writes from clients ---------------------------------------------------------------------------
    def _guard_writes(self) -> None:
        """Every client write passes here first: one to a measurement or an out-signal is BadNotWritable; one to
        a machine another session holds, or a speed for a machine the writer does not hold, BadUserAccessDenied
        (counted); a set-point or speed that is NaN or out of range BadOutOfRange (counted), all before it
        reaches the address space; a value of the wrong type is asyncua's BadTypeMismatch; an accepted in-signal
        then drives the ADCS logic."""
        service = self.server.iserver.attribute_service
        original = service.write

        async def write(params: ua.WriteParameters, user: Any = None) -> list[ua.StatusCode]:
            keys = {node_id: key for key, node_id in self.variables.items()}
            session = getattr(user, "name", None)
            results: list[ua.StatusCode | None] = [None] * len(params.NodesToWrite)
            accepted = []
            for index, item in enumerate(params.NodesToWrite):
                key = keys.get(item.NodeId)
                value = item.Value.Value.Value if item.Value is not None and item.Value.Value is not None else None
                ours = key is not None and item.AttributeId == ua.AttributeIds.Value
                if ours and item.NodeId not in self.writable:
                    results[index] = ua.StatusCode(ua.StatusCodes.BadNotWritable)  # a measurement, an out-signal
                elif ours and self._held_by_another(key, session):
                    self.counts.foreign_writes += 1
                    results[index] = ua.StatusCode(ua.StatusCodes.BadUserAccessDenied)
                elif ours and self._not_granted(key, session):
                    self.counts.ungranted_writes += 1
                    results[index] = ua.StatusCode(ua.StatusCodes.BadUserAccessDenied)
                elif ours and not self._acceptable(key, value):
                    self.counts.refused[key] = self.counts.refused.get(key, 0) + 1
                    results[index] = ua.StatusCode(ua.StatusCodes.BadOutOfRange)
                else:
                    accepted.append(index)
            if accepted:
                subset = ua.WriteParameters()
                subset.NodesToWrite = [params.NodesToWrite[i] for i in accepted]
                for index, status in zip(accepted, await original(subset, user=user) if user is not None
                                         else await original(subset)):
                    results[index] = status
                    item = params.NodesToWrite[index]
                    key = keys.get(item.NodeId)
                    if key is not None and status.is_good():
                        await self._on_write(key, item.Value.Value.Value, session)
            return results  # type: ignore[return-value]

        service.write = write

    def _machine_of(self, key: str) -> Machine | None:
        """The machine whose grant guards ``key``: one of its in-signals or its D-WIS set-point."""
        return next((m for m in self.machines if key in m.in_signals or key == m.setpoint_signal), None)

    def _held_by_another(self, key: str, session: str | None) -> bool:
        """Whether ``key`` is an in-signal or the set-point of a machine granted to a session other than
        ``session``."""
        machine = self._machine_of(key)
        return machine is not None and machine.granted and machine.owner != session

    def _not_granted(self, key: str, session: str | None) -> bool:
        """A speed for a machine not granted to ``session``, or a D-WIS set-point for one the watchdog took (until
        it is granted again): refused, where the demonstrator takes it and ignores it without a word."""
        machine = self._machine_of(key)
        if machine is None:
            return False
        if key == f"in.{machine.speed}":
            return not (machine.granted and machine.owner == session)
        return key == machine.setpoint_signal and machine.tripped

    def _acceptable(self, key: str, value: Any) -> bool:
        """What a client may write: finite numbers, set-points within the rig's ranges (as the topics check)."""
        if isinstance(value, bool) or value is None:
            return True
        if not isinstance(value, (int, float)) or not math.isfinite(value):
            return False
        setpoint = next((s for s in SETPOINTS if s.node_id == key), None)
        machine = next((m for m in self.machines if key == f"in.{m.speed}"), None)
        try:
            if setpoint is not None:
                _check(setpoint.topic.name, value / setpoint.to_si, self.limits)
            elif machine is not None:
                _check(machine.topic, value * machine.to_topic, self.limits)
        except SetpointError:
            return False
        return not key.endswith(("AccelerationLimit", "Delay")) or value >= 0.0

    async def _on_write(self, key: str, value: Any, session: str | None = None) -> None:
        ros = self.ros
        if ros is None:
            return
        self.in_values[key] = value
        machine = self._machine_of(key)
        if machine is None:
            return
        x = machine.name
        if key == machine.setpoint_signal:  # a D-WIS set-point recommendation: what the machine now follows
            signal = next(s for s in SETPOINTS if s.node_id == key)
            machine.setpoint = float(value) / signal.to_si * machine.measured_to_si
            self.deliver(f"out.Actual{x}SpeedSetPoint", machine.setpoint)
            ros.publish(signal.topic.name, float(value) / signal.to_si)
        elif key == f"in.RequestControl{x}":
            if value and not machine.granted:
                machine.granted, machine.owner, machine.heartbeat = True, session, None
                machine.heartbeat_at, machine.tripped = time.monotonic(), False
                await self._set(f"out.{x}ControlGranted", True)
            elif not value and machine.granted:
                await self._drop(machine, trip=False)
        elif key == f"in.{x}HeartBeat":
            if value != machine.heartbeat:
                machine.heartbeat, machine.heartbeat_at = value, time.monotonic()
        elif key == f"in.MaxRefreshDelay{x}Heartbeat":
            await self._set(f"out.Max{x}RefreshDelay", float(value))
        elif key == f"in.Requested{x}AccelerationLimit":
            machine.limit = float(value)
        elif key == f"in.{machine.speed}":
            if not machine.limit > 0.0:  # as the demonstrator: a speed without its acceleration limit is ignored
                self.counts.ignored_speeds += 1
                return
            self._command(machine, float(value), machine.limit)
        elif key == "in.RequestedZeroWOB":
            await self._set("out.SWOBTaring", bool(value))
            if value:
                ros.zero_wob.publish(Empty())
        elif key == "in.RequestedZeroTorque" and value:
            self.counts.unsupported_requests += 1
        elif key == "in.RequestedMaxTorqueLimit" and value:
            ros.set_parameter("top_drive.max_torque", float(value), lambda: None)
            await self._set("out.ActualMaxRotationTorqueLimit", float(value))
        elif key == "in.RequestedOpenIBOP":
            await self._set("out.OpeniBOPCommand", bool(value))

    def _command(self, machine: Machine, speed: float, limit: float) -> None:
        """The machine's acceleration limit into the simulator's parameter, then its speed onto its topic."""
        assert self.ros is not None
        ros = self.ros
        machine.setpoint = speed
        self.deliver(f"out.Actual{machine.name}SpeedSetPoint", speed)
        ros.set_parameter(machine.limit_parameter, limit * machine.limit_to_parameter,
                          lambda: ros.publish(machine.topic, speed * machine.to_topic))

    async def _drop(self, machine: Machine, trip: bool) -> None:
        """The grant gone (released, or its heartbeat silent): the request reset so that control comes back only
        when asked for again; after a trip, the machine to its safe state (the SMM) after its SMM delay."""
        machine.granted, machine.owner = False, None
        await self._set(f"out.{machine.name}ControlGranted", False)
        await self._set(f"in.RequestControl{machine.name}", False)
        if trip:
            machine.trips += 1
            machine.tripped = True
            self.counts.watchdog_trips += 1
        if self.ros is None or not (trip or machine.stops):
            return
        x = machine.name
        delay = float(self.in_values.get(f"in.{x}SMMDelay", 0.0)) if trip else 0.0
        asyncio.get_running_loop().call_later(delay, self._safe_state, machine)

    def _safe_state(self, machine: Machine) -> None:
        """The safe-mode manoeuvre: hoisting stops; rotation goes to its SMM speed request (0 unless written);
        the pumps go to theirs if one was written, else hold. At the SMM acceleration limit where one is
        written, else the client's last. Not while the machine is granted again."""
        if machine.granted or self.ros is None:
            return
        x = machine.name
        request = self.in_values.get(f"in.{x}SMMSpeedRequest", 0.0)
        if not machine.stops and not request:
            return  # the pumps hold
        smm_limit = float(self.in_values.get(f"in.{x}SMMAccelerationLimit", 0.0))
        limit = smm_limit if smm_limit > 0.0 else machine.limit
        target = float(request) if x != "Hoisting" else 0.0
        if limit > 0.0:
            self._command(machine, target, limit)
        else:  # no limit was ever given: the simulator's own acceleration limit
            machine.setpoint = target
            self.deliver(f"out.Actual{x}SpeedSetPoint", target)
            self.ros.publish(machine.topic, target * machine.to_topic)

    async def heartbeats(self) -> None:
        """The out-heartbeats every HEARTBEAT_PERIOD, the IBOP's travel, and the watchdog: a granted machine whose
        last in-heartbeat is its MaxRefreshDelay old is dropped then, woken for it, not at the next out-beat."""
        beat, next_beat = 0, time.monotonic() + HEARTBEAT_PERIOD
        while True:
            deadlines = [machine.heartbeat_at + self._refresh_delay(machine) for machine in self.machines
                         if machine.granted]
            wait = min([next_beat, *deadlines]) - time.monotonic()
            if wait > 0.0:
                await asyncio.sleep(wait)
            now = time.monotonic()
            if now >= next_beat:
                beat = (beat + 1) % 255
                next_beat = max(next_beat + HEARTBEAT_PERIOD, now)
                for name in HEARTBEATS:
                    await self._set(f"out.{name}HeartBeat", beat)
                opening = 1.0 if self.in_values.get("in.RequestedOpenIBOP") else -1.0
                status = float(self.in_values.get("out.OpeniBOPStatus", 0.0))
                travel = min(1.0, max(0.0, status + opening * IBOP_SPEED * HEARTBEAT_PERIOD))
                if travel != status:
                    self.in_values["out.OpeniBOPStatus"] = travel
                    await self._set("out.OpeniBOPStatus", travel)
            for machine in self.machines:
                if machine.granted and now - machine.heartbeat_at >= self._refresh_delay(machine):
                    await self._drop(machine, trip=True)

    def _refresh_delay(self, machine: Machine) -> float:
        return float(self.in_values.get(f"in.MaxRefreshDelay{machine.name}Heartbeat", DEFAULT_REFRESH_DELAY))

    def status(self) -> dict[str, Any]:
        return {"watchdog_trips": self.counts.watchdog_trips, "ignored_speeds": self.counts.ignored_speeds,
                "foreign_writes": self.counts.foreign_writes, "ungranted_writes": self.counts.ungranted_writes,
                "unsupported_requests": self.counts.unsupported_requests,
                "refused_calls": self.counts.refused_calls,
                "rejected_writes": sum(self.counts.refused.values()),
                **{f"{m.name.lower()}_granted": m.granted for m in self.machines}}


def _initial(text: str, kind: ua.VariantType) -> Any:
    """A provided variable's InitialValue as its type ("" is the type's zero)."""
    if kind == ua.VariantType.String:
        return text
    if kind == BOOLEAN:
        return text.strip().lower() == "true"
    try:
        number = float(text) if text.strip() else 0.0
    except ValueError:
        raise BlackboardError(f"InitialValue {text!r}: not a number") from None
    return number if kind in (DOUBLE, ua.VariantType.Float) else int(number)


def _check(topic: str, value: float, params: dict) -> None:
    kind = {RPM_SETPOINT.name: RPM, BLOCK_VELOCITY_SETPOINT.name: BLOCK_VELOCITY, FLOW_RATE_SETPOINT.name: FLOW}[topic]
    if kind == RPM:
        check_setpoint(kind, value, float(params["limits.max_rpm"]))
    else:
        check_machine_setpoint(kind, value, params)


def _string(name: str) -> ua.Argument:
    argument = ua.Argument()
    argument.Name = name
    argument.DataType = ua.NodeId(ua.ObjectIds.String)
    argument.ValueRank = -1
    return argument


def _string_array(name: str) -> ua.Argument:
    argument = _string(name)
    argument.ValueRank = 1
    argument.ArrayDimensions = [0]
    return argument


def check_address(host: str, port: int, certificate: str | None, private_key: str | None,
                  beyond_loopback: str = "the bridge needs --certificate and --private-key (Basic256Sha256, no "
                                         "anonymous sessions)") -> None:
    """One line for what cannot serve: a port out of range, a key without its certificate or a file missing, a
    bind beyond loopback without a certificate (anonymous sessions stay on this machine; ``beyond_loopback`` says
    why)."""
    if not 1 <= port <= 65535:
        raise ConfigError(f"--port {port}: expected a port in [1, 65535]")
    if (certificate is None) != (private_key is None):
        raise ConfigError("--certificate and --private-key go together")
    for flag, path in (("--certificate", certificate), ("--private-key", private_key)):
        if path is not None and not Path(path).is_file():
            raise ConfigError(f"{flag} {path}: no such file")
    try:
        loopback = ipaddress.ip_address(socket.gethostbyname(host)).is_loopback
    except (OSError, ValueError):
        raise ConfigError(f"--host {host}: not an address of this machine") from None
    if not loopback and certificate is None:
        raise ConfigError(f"--host {host}: beyond loopback {beyond_loopback}")


def chosen_measurements(topics: Sequence[str] | None) -> tuple[Signal, ...]:
    """The measurements of ``--topics`` (every one without it); an unknown name is one line naming the known."""
    if topics is None:
        return MEASUREMENTS
    known = {signal.topic.name for signal in MEASUREMENTS}
    for topic in topics:
        if topic.lstrip("/") not in known:
            raise ConfigError(f"--topics {topic}: not a topic the bridge serves; one of {', '.join(sorted(known))}")
    wanted = {topic.lstrip("/") for topic in topics}
    return tuple(signal for signal in MEASUREMENTS if signal.topic.name in wanted)


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    own, ros = split_ros_args(argv)
    parser = OneLineParser(prog="drill_sim_opcua", description=__doc__.splitlines()[0])
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, default=48030)
    parser.add_argument("--certificate", metavar="FILE", help="the server's certificate (DER or PEM)")
    parser.add_argument("--private-key", metavar="FILE", help="its private key (PEM)")
    parser.add_argument("--topics", nargs="+", metavar="TOPIC",
                        help="serve only the measurements of these topics (default: all of them)")
    args = parser.parse_args(own)
    try:
        check_address(args.host, args.port, args.certificate, args.private_key)
        measurements = chosen_measurements(args.topics)
    except ConfigError as error:
        say_error("drill_sim_opcua", error)
        return 2
    stop = StopRequest(["drill_sim_opcua", *ros])
    bridge = OpcUaBridge(args.host, args.port, Path(args.certificate) if args.certificate else None,
                         Path(args.private_key) if args.private_key else None, measurements)
    node = RosSide(bridge.deliver, measurements)
    bridge.ros = node
    try:
        return serve_beside_ros(node, lambda: _serve(bridge, node, stop))
    except OSError as error:
        say_error("drill_sim_opcua", ConfigError(f"{bridge.url}: {error.strerror or error}"))
        return 2


async def _serve(bridge: OpcUaBridge, node: RosSide, stop: StopRequest) -> int:
    bridge.loop = asyncio.get_running_loop()
    await bridge.start()
    node.get_logger().info(f"serving {bridge.url} (DDHubServer at namespace 2; "
                           f"{'Basic256Sha256 Sign&Encrypt' if bridge.certificate else 'anonymous, loopback only'})")
    tasks = [asyncio.create_task(bridge.write_values()), asyncio.create_task(bridge.heartbeats())]
    try:
        while not stop.requested and rclpy.ok():
            await asyncio.sleep(1.0)
            array = diagnostics(time.time_ns(), "drill_sim: opcua bridge", 0, "serving", bridge.status())
            node.diagnostics_publisher.publish(array)
    finally:
        bridge.loop = None  # rclpy's thread delivers nothing more
        for task in tasks:
            task.cancel()
        await bridge.server.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
