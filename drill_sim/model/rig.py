"""The rig's machines as the kernel's inputs (docs/rig.md): the drawworks and its autodriller, the top drive's
limits, the pumps and the mud's flow path. The laws themselves are in ``kernel`` (``block_step``,
``autodriller``, ``friction_loss``, ``circulation_step``); this module turns parameters into their constants.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from . import kernel as k
from .parameters import SPECS, Value
from .scenario import AUTODRILLER_PARAMETER, MACHINE_LIMITS
from .wellbore import WellPath

AUTODRILLER_MODES = SPECS[AUTODRILLER_PARAMETER].choices  # in the order of the kernel's AUTODRILLER_NONE, _WOB, _ROP
M_PER_H = 1.0 / 3600.0              # m/s in one m/h
M3_S_PER_L_MIN = 1.0 / 60000.0      # m^3/s in one L/min
# Where each of the machines' runtime limits goes in the kernel's ``p``: (slot, SI per unit of the parameter,
# times dt: a change per step).
MACHINE_LIMIT_SLOTS = {
    "hoist.max_acceleration": (k.P_BLOCK_MAX_CHANGE, 1.0, True),
    "hoist.max_rop": (k.P_MAX_ROP, M_PER_H, False),
    "hoist.max_wob": (k.P_MAX_WOB, 1.0, False),
    "top_drive.max_acceleration": (k.P_TOP_MAX_CHANGE, 1.0, True),
    "top_drive.max_torque": (k.P_TAU_MAX, 1.0, False),
    "pumps.max_acceleration": (k.P_PUMP_MAX_CHANGE, M3_S_PER_L_MIN, False),
}
assert tuple(MACHINE_LIMIT_SLOTS) == MACHINE_LIMITS
NOZZLE_DISCHARGE_COEFFICIENT = 0.95  # C_d of the bit's nozzles (API RP 13D)
AUTODRILLER_TIME_CONSTANT = 3.0      # s: T of the default wob loop, kp = 1/(K_a T)
TUNING_RPM = 60.0                    # rev/min: the default integral time's speed when surface.rpm is 0
# Slips are refused while the block or the string's top moves faster than this (a driller sets them at rest).
SLIPS_BLOCK_SPEED = 1e-3            # m/s
SLIPS_TOP_SPEED = 0.1               # rad/s (about 1 rpm)


def axial_stiffness(params: Mapping[str, Value]) -> float:
    """K_a = E A_p / L_p: the drill pipe as an axial spring, N/m (the BHA is rigid)."""
    outer, inner = float(params["string.pipe_outer_diameter"]), float(params["string.pipe_inner_diameter"])
    area = math.pi / 4.0 * (outer ** 2 - inner ** 2)
    return float(params["string.youngs_modulus"]) * area / float(params["string.pipe_length"])


@dataclass(frozen=True)
class Hoist:
    """The drawworks' speed limit, the string's axial stiffness and the wob autodriller's gains (its runtime limits,
    MACHINE_LIMITS, are written into ``p`` from the parameters)."""

    max_speed: float         # m/s
    axial_stiffness: float   # K_a, N/m
    wob_kp: float            # m/s per N
    wob_ki: float            # m/s^2 per N


def drill_off_time(params: Mapping[str, Value], stiffness: float) -> float:
    """T_do = 2 pi a zeta eps / (K_a Omega_o), s: on bottom dW/dt = K_a (v_b - V(W)) and the bit's law gives
    dV/dW = Omega / (2 pi a zeta eps), so a held block drills off with this time constant (at surface.rpm, or
    TUNING_RPM from rest)."""
    speed = (float(params["surface.rpm"]) or TUNING_RPM) * 2.0 * math.pi / 60.0
    cutting = float(params["bit.radius"]) * float(params["bit.force_ratio"]) * float(params["rock.intrinsic_specific_energy"])
    return 2.0 * math.pi * cutting / (stiffness * speed)


def hoist_from(params: Mapping[str, Value]) -> Hoist:
    """The drawworks of ``params``. The default wob gains put the PI's zero on the drill-off pole (ki = kp / T_do),
    so that the loop is first order with time constant T: kp = 1/(K_a T)."""
    stiffness = axial_stiffness(params)
    kp = float(params["hoist.wob_kp"]) or 1.0 / (stiffness * AUTODRILLER_TIME_CONSTANT)
    ki = float(params["hoist.wob_ki"]) or kp / drill_off_time(params, stiffness)
    return Hoist(max_speed=float(params["hoist.max_speed"]), axial_stiffness=stiffness, wob_kp=kp, wob_ki=ki)


@dataclass(frozen=True)
class FlowSection:
    """One stretch of the mud's path: a bore (pipe flow) or an annulus (slot flow)."""

    name: str
    length: float     # m
    diameter: float   # m: the bore, or the annulus' hydraulic diameter D_out - D_in
    area: float       # m^2 of flow
    annulus: bool


@dataclass(frozen=True)
class Hydraulics:
    """The mud's path from the standpipe to the flow line, and what sets the pressure's rise."""

    sections: tuple[FlowSection, ...]  # kernel.HYDRAULIC_SECTIONS of them, in the kernel's order
    nozzle: float                      # rho / (2 C_d^2 A_n^2), Pa s^2/m^6
    capacitance: float                 # V c, m^3/Pa: the mud volume of the string times its compressibility
    bit_tvd: float                     # m


def _bore(name: str, length: float, diameter: float) -> FlowSection:
    return FlowSection(name, length, diameter, math.pi / 4.0 * diameter ** 2, False)


def _annulus(name: str, length: float, outer: float, inner: float) -> FlowSection:
    return FlowSection(name, length, outer - inner, math.pi / 4.0 * (outer ** 2 - inner ** 2), True)


def hydraulics_from(params: Mapping[str, Value], path: WellPath) -> Hydraulics:
    """The sections of docs/rig.md: the surface lines (as pumps.surface_equivalent_length of the pipe's bore),
    the pipe's and the BHA's bores, the annulus at the BHA and at the pipe in open hole and in casing."""
    pipe_length, bha_length = float(params["string.pipe_length"]), float(params["string.bha_length"])
    pipe_outer, pipe_inner = float(params["string.pipe_outer_diameter"]), float(params["string.pipe_inner_diameter"])
    bha_outer, bha_inner = float(params["string.bha_outer_diameter"]), float(params["string.bha_inner_diameter"])
    hole = float(params["wellbore.hole_diameter"]) or 2.0 * float(params["bit.radius"])
    casing = float(params["wellbore.casing_inner_diameter"]) or hole
    shoe = min(float(params["wellbore.casing_shoe_depth"]), pipe_length)
    bha_hole = casing if pipe_length + 0.5 * bha_length < shoe else hole
    sections = (
        _bore("surface lines", float(params["pumps.surface_equivalent_length"]), pipe_inner),
        _bore("drill pipe", pipe_length, pipe_inner),
        _bore("BHA", bha_length, bha_inner),
        _annulus("annulus at the BHA", bha_length, bha_hole, bha_outer),
        _annulus("annulus at the pipe, open hole", pipe_length - shoe, hole, pipe_outer),
        _annulus("annulus at the pipe, cased", shoe, casing, pipe_outer),
    )
    density = float(params["string.mud_density"])
    nozzle_area = float(params["bit.nozzle_area"])
    volume = sum(section.area * section.length for section in sections[1:3])
    bit_depth = pipe_length + bha_length
    return Hydraulics(sections, density / (2.0 * NOZZLE_DISCHARGE_COEFFICIENT ** 2 * nozzle_area ** 2),
                      volume * float(params["mud.compressibility"]), float(path.terms([bit_depth]).tvd[0]))
