"""drill_sim's signals as D-WIS sees them (docs/opcua.md): one ``DrillingDataPoint`` per signal, typed with the
vocabulary's classes, its quantity and SI unit, and the provider variable that holds its value; SPARQL over them
through rdflib (drill_sim.live.blackboard answers the blackboard's methods over it).
"""
from __future__ import annotations

from dataclasses import dataclass

from rdflib import RDF, Graph, Namespace

from drill_sim.model.lumped import RPM_TO_RAD_S
from drill_sim.model.rig import M3_S_PER_L_MIN as L_MIN_TO_M3_S
from drill_sim.topics import (
    BIT_DEPTH,
    BIT_ROP,
    BLOCK_VELOCITY_SETPOINT,
    FLOW_RATE,
    FLOW_RATE_SETPOINT,
    HOLE_DEPTH,
    RPM_SETPOINT,
    Topic,
    measured_topic,
)

DDHUB = Namespace("http://ddhub.no/")
QUANTITY = Namespace("http://ddhub.no/UnitAndQuantity/")
DICTIONARIES = "http://ddhub.no/DDHubDictionaries"      # the blackboard's namespace: index 2
VARIABLES = "http://ddhub.no/drill_sim/Variables/"      # the provider variables, NodeId s=drill_sim.<ID>
DATA_POINTS = Namespace("http://ddhub.no/drill_sim/DataPoints/")
SIGNALS = Namespace(VARIABLES)


@dataclass(frozen=True)
class Signal:
    """One provider variable: its D-WIS class, where its value comes from (or goes to, for a set-point), the
    factor from the topic's unit to SI, the quantity and unit, and for a set-point the control system it feeds."""

    id: str                 # the variable is s=drill_sim.<id>
    dwis_class: str
    topic: Topic
    to_si: float
    quantity: str
    unit: str
    machine: str = ""       # "": always; "drawworks" / "pumps": only where that machine is modelled
    recommendation_for: str = ""  # set-points: the control system (Rotation, Hoisting, Circulation)

    @property
    def node_id(self) -> str:
        return f"drill_sim.{self.id}"

    @property
    def setpoint(self) -> bool:
        return bool(self.recommendation_for)

    @property
    def classes(self) -> tuple[str, ...]:
        """Its D-WIS classes: the quantity's, then Measurement, or SetPoint and Command for a set-point."""
        return (self.dwis_class, "SetPoint", "Command") if self.setpoint else (self.dwis_class, "Measurement")


# The measurements a rig gives (the sensors' read-outs where drill_sim has a sensor, else the model's value) and the
# three set-points; SI units: N, N*m, rad/s, m, m/s, Pa, m^3/s.
MEASUREMENTS = (
    Signal("HookLoad", "HookLoad", measured_topic("hook_load"), 1.0, "ForceQuantity", "Newton"),
    Signal("SurfaceTorque", "SurfaceTorque", measured_topic("torque"), 1.0, "TorqueQuantity", "NewtonMeter"),
    Signal("SurfaceRPM", "SurfaceRPM", measured_topic("rpm"), RPM_TO_RAD_S, "AngularVelocityQuantity",
           "RadianPerSecond"),
    Signal("WOB", "WOB", measured_topic("wob"), 1.0, "ForceQuantity", "Newton", machine="drawworks"),
    Signal("BitDepth", "BitDepth", BIT_DEPTH, 1.0, "DepthQuantity", "Metre"),
    Signal("HoleDepth", "HoleDepth", HOLE_DEPTH, 1.0, "DepthQuantity", "Metre", machine="drawworks"),
    Signal("HookPosition", "HookPosition", measured_topic("block_position"), 1.0, "PositionQuantity", "Metre",
           machine="drawworks"),
    Signal("HookVelocity", "HookVelocity", measured_topic("block_velocity"), 1.0, "VelocityQuantity",
           "MetrePerSecond", machine="drawworks"),
    Signal("ROP", "ROP", BIT_ROP, 1.0, "VelocityQuantity", "MetrePerSecond"),
    Signal("SPP", "SPP", measured_topic("standpipe_pressure"), 1.0, "PressureQuantity", "Pascal", machine="pumps"),
    Signal("FlowRateIn", "FlowRateIn", FLOW_RATE, L_MIN_TO_M3_S, "VolumetricFlowRateQuantity", "CubicMetrePerSecond",
           machine="pumps"),
    Signal("FlowRateOut", "FlowRateOut", measured_topic("flow_out"), L_MIN_TO_M3_S, "VolumetricFlowRateQuantity",
           "CubicMetrePerSecond", machine="pumps"),
)
SETPOINTS = (
    Signal("SurfaceRPMSetPoint", "SurfaceRPMSetPoint", RPM_SETPOINT, RPM_TO_RAD_S, "AngularVelocityQuantity",
           "RadianPerSecond", recommendation_for="RotationControlSystem"),
    Signal("TopOfStringVelocitySetPoint", "TopOfStringVelocitySetPoint", BLOCK_VELOCITY_SETPOINT, 1.0,
           "VelocityQuantity", "MetrePerSecond", machine="drawworks", recommendation_for="HoistingControlSystem"),
    Signal("FlowRateInSetPoint", "FlowRateInSetPoint", FLOW_RATE_SETPOINT, L_MIN_TO_M3_S,
           "VolumetricFlowRateQuantity", "CubicMetrePerSecond", machine="pumps",
           recommendation_for="CirculationControlSystem"),
)


def signals(machines: set[str]) -> tuple[Signal, ...]:
    """The signals of a rig with ``machines`` ({"drawworks", "pumps"} or fewer)."""
    return tuple(s for s in (*MEASUREMENTS, *SETPOINTS) if not s.machine or s.machine in machines)


def manifest(served: tuple[Signal, ...]) -> Graph:
    """The D-WIS manifest of the served signals. Each data point's classes are given both ways D-WIS software
    asks for them: ``rdf:type`` (the vocabulary's examples) and ``ddhub:BelongsToClass`` (the ADCS demonstrator's
    manifests), so that a query in either style finds it."""
    graph = Graph()
    graph.bind("ddhub", DDHUB)
    graph.bind("quantity", QUANTITY)
    for signal in served:
        point = DATA_POINTS[signal.id]
        graph.add((point, RDF.type, DDHUB.DrillingDataPoint))
        for dwis_class in signal.classes:
            graph.add((point, RDF.type, DDHUB[dwis_class]))
            graph.add((point, DDHUB.BelongsToClass, DDHUB[dwis_class]))
        graph.add((point, DDHUB.HasDynamicValue, SIGNALS[signal.node_id]))
        graph.add((SIGNALS[signal.node_id], RDF.type, DDHUB.DynamicDrillingSignal))
        graph.add((point, DDHUB.IsOfMeasurableQuantity, QUANTITY[signal.quantity]))
        graph.add((point, DDHUB.HasUnitOfMeasure, QUANTITY[signal.unit]))
        if signal.setpoint:
            graph.add((point, DDHUB.IsSetPointRecommendationFor, DDHUB[signal.recommendation_for]))
    return graph
