"""Every topic drill_sim reads or writes: its name, type and unit (docs/interfaces.md).

Names are relative so that ``-r __ns:=/rig1`` moves a whole rig; bags of the
offline tools use the root namespace.
"""
from __future__ import annotations

from dataclasses import dataclass

FLOAT64 = "std_msgs/msg/Float64"
STRING = "std_msgs/msg/String"
WRENCH_STAMPED = "geometry_msgs/msg/WrenchStamped"
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
DIAGNOSTIC_ARRAY = "diagnostic_msgs/msg/DiagnosticArray"
FLOAT64_MULTI_ARRAY = "std_msgs/msg/Float64MultiArray"

BIT_FRAME = "bit"


@dataclass(frozen=True)
class Topic:
    name: str
    msgtype: str
    description: str

    def in_namespace(self, namespace: str = "/") -> str:
        """The resolved name: absolute names stay, relative ones go under ``namespace``."""
        if self.name.startswith("/"):
            return self.name
        return namespace.rstrip("/") + "/" + self.name


RPM_SETPOINT = Topic("surface/rpm_setpoint", FLOAT64, "surface rotary speed setpoint, rev/min")
HOOK_LOAD_SETPOINT = Topic("surface/hook_load_setpoint", FLOAT64, "hook load setpoint, N")
WOB_SETPOINT = Topic("surface/wob_setpoint", FLOAT64, "applied weight W_o setpoint, N")
TORQUE_SETPOINT = Topic("surface/torque_setpoint", FLOAT64, "top-drive motor torque command, N*m "
                        "(top_drive.command: torque; clipped to the motor limits)")
INPUTS = (RPM_SETPOINT, HOOK_LOAD_SETPOINT, WOB_SETPOINT, TORQUE_SETPOINT)

BIT_TORQUE = Topic("bit/torque", FLOAT64, "torque on bit T, N*m")
BIT_WEIGHT = Topic("bit/weight", FLOAT64, "weight on bit W, N")
BIT_ANGULAR_VELOCITY = Topic("bit/angular_velocity", FLOAT64, "bit speed Omega, rad/s")
BIT_RPM = Topic("bit/rpm", FLOAT64, "bit speed, rev/min")
BIT_DEPTH_OF_CUT = Topic("bit/depth_of_cut", FLOAT64, "depth of cut per revolution, all blades, m")
BIT_ROP = Topic("bit/rate_of_penetration", FLOAT64, "rate of penetration V, m/s")
BIT_DEPTH = Topic("bit/depth", FLOAT64, "bit depth U, m")
BIT_WRENCH = Topic("bit/wrench", WRENCH_STAMPED, "force.z = W, torque.z = T, frame bit")
BIT_TWIST = Topic("bit/twist", TWIST_STAMPED, "angular.z = Omega, linear.z = V, frame bit")
SURFACE_TORQUE = Topic("surface/torque", FLOAT64, "string torque at the top C*(Phi_top - Phi), N*m")
SURFACE_RPM = Topic("surface/rpm", FLOAT64, "surface speed, rev/min: the setpoint (ideal top drive) or the "
                    "top-drive speed (pi)")
SURFACE_MOTOR_TORQUE = Topic("surface/motor_torque", FLOAT64, "top-drive motor torque, N*m (ideal: the string "
                             "torque it holds)")
SURFACE_HOOK_LOAD = Topic("surface/hook_load", FLOAT64, "applied hook load, N")
SURFACE_HOOK_VELOCITY = Topic("surface/hook_velocity", FLOAT64, "axial velocity of the top of the string (down), "
                              "m/s; the bit's for the axially rigid lumped string")
STICK_SLIP_SEVERITY = Topic("bit/stick_slip_severity", FLOAT64,
                            "(max - min) / (2 mean) of bit speed over the last 20 s")
STICK_FRACTION = Topic("metrics/stick_fraction", FLOAT64, "fraction of the last 20 s stuck")
MSE = Topic("metrics/mse", FLOAT64, "mechanical specific energy at the bit over the last 20 s, Pa")
CLOCK = Topic("/clock", CLOCK_TYPE, "simulated time, from 0")
DIAGNOSTICS = Topic("/diagnostics", DIAGNOSTIC_ARRAY, "1 Hz node status")

# Distributed string only, 10 per simulated second: 64 evenly spaced points from the top to the BHA.
TORQUE_PROFILE = Topic("string/torque_profile", FLOAT64_MULTI_ARRAY, "torque tau(x) along the pipe, N*m")
SPEED_PROFILE = Topic("string/speed_profile", FLOAT64_MULTI_ARRAY, "angular velocity omega(x) along the pipe, rad/s")
NORMAL_FORCE_PROFILE = Topic("string/normal_force_profile", FLOAT64_MULTI_ARRAY,
                             "normal force per metre n(x) with which the pipe presses on the wall, N/m")
PROFILE_TOPICS = (TORQUE_PROFILE, SPEED_PROFILE, NORMAL_FORCE_PROFILE)  # the rows of kernel.fill_profile

# Read by the reference controllers (drill_sim_controller), not by the simulator.
RPM_REFERENCE = Topic("controller/rpm_reference", FLOAT64, "reference surface speed of a controller, rev/min")

# Bag only: runtime rock-parameter and controller changes as "name=value", at the simulated time they took effect.
PARAMETER_CHANGES = Topic("drill_sim/parameter_changes", STRING, "runtime parameter change, name=value")

# Published once per output sample, in this order, in the node and in bags.
SAMPLE_TOPICS = (
    BIT_TORQUE, BIT_WEIGHT, BIT_ANGULAR_VELOCITY, BIT_RPM, BIT_DEPTH_OF_CUT, BIT_ROP, BIT_DEPTH,
    BIT_WRENCH, BIT_TWIST, SURFACE_TORQUE, SURFACE_RPM, SURFACE_HOOK_LOAD,
    STICK_SLIP_SEVERITY, STICK_FRACTION, MSE, SURFACE_MOTOR_TORQUE, SURFACE_HOOK_VELOCITY, CLOCK,
)

# Every topic drill_sim bags may hold, in the root namespace.
BAG_TOPICS = INPUTS + (PARAMETER_CHANGES,) + SAMPLE_TOPICS  # distributed-string bags add PROFILE_TOPICS
