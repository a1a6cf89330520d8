"""The well's path and the inputs of wall friction (docs/wellbore.md): survey, minimum curvature, normal-force terms.

The path between survey stations is the minimum-curvature arc: constant curvature, the unit
tangent interpolated on the great circle between the stations' tangents, as every survey
program computes it. Coordinates: x north, y east, z down (gravity along +z).

Where the pipe lies on the wall it presses on it, per metre, with (soft string)

    n = |w (g - (g.t) t) + T dt/ds|,

g the unit vector of gravity, t the unit tangent, w the buoyant weight per metre and T the
live tension. Both terms are normal to t, so n^2 = (w sin theta)^2 + 2 w T (g . dt/ds) + T^2 kappa^2:
this module gives the three path terms sin^2 theta, g . dt/ds and kappa^2 at any measured depth,
and the kernel (``kernel.normal_force``) evaluates the law with the tension of each step.
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from . import kernel
from .survey import DOGLEG_LENGTH

if TYPE_CHECKING:
    from .parameters import Value

def unit_tangent(inclination: float, azimuth: float) -> np.ndarray:
    return np.array([math.sin(inclination) * math.cos(azimuth), math.sin(inclination) * math.sin(azimuth),
                     math.cos(inclination)])


@dataclass(frozen=True)
class PathTerms:
    """The path at a set of measured depths: what the normal force and the axial weight need."""

    md: np.ndarray                 # m
    tvd: np.ndarray                # true vertical depth, m
    cos_inclination: np.ndarray    # g . t: the axial share of the weight
    sin2_inclination: np.ndarray   # |g - (g.t) t|^2
    gravity_bend: np.ndarray       # g . dt/ds, 1/m
    curvature2: np.ndarray         # kappa^2 = |dt/ds|^2, 1/m^2


class WellPath:
    """A minimum-curvature path through survey stations; straight along the last tangent past the last one."""

    def __init__(self, md: Sequence[float], inclination_deg: Sequence[float], azimuth_deg: Sequence[float]) -> None:
        if not md:
            md, inclination_deg, azimuth_deg = (0.0,), (0.0,), (0.0,)
        self.md = np.asarray(md, dtype=float)
        self.tangents = np.array([unit_tangent(math.radians(i), math.radians(a))
                                  for i, a in zip(inclination_deg, azimuth_deg)])
        count = len(self.md)
        self.doglegs = np.array([float(np.arccos(np.clip(self.tangents[j] @ self.tangents[j + 1], -1.0, 1.0)))
                                 for j in range(count - 1)])
        # Station positions: each arc adds (L / beta) tan(beta / 2) (t_1 + t_2), L (t_1 + t_2) / 2 when straight.
        positions = [np.zeros(3)]
        for j in range(count - 1):
            length, beta = self.md[j + 1] - self.md[j], self.doglegs[j]
            factor = length / beta * math.tan(beta / 2) if beta > 1e-12 else length / 2
            positions.append(positions[-1] + factor * (self.tangents[j] + self.tangents[j + 1]))
        self.positions = np.array(positions)

    @property
    def vertical(self) -> bool:
        """No inclination anywhere: no wall contact."""
        return bool(np.all(self.tangents[:, 2] == 1.0))

    @property
    def max_dogleg_severity(self) -> float:
        """deg per 30 m over the survey's intervals."""
        if not len(self.doglegs):
            return 0.0
        return float(np.max(np.degrees(self.doglegs) * DOGLEG_LENGTH / np.diff(self.md)))

    def station_before(self, md: float) -> int:
        """The survey interval holding ``md``: the index of the station at or above it."""
        return min(max(int(np.searchsorted(self.md, md, side="right")) - 1, 0), len(self.md) - 1)

    def terms(self, md: np.ndarray, station: int | None = None) -> PathTerms:
        """The path terms at measured depths ``md`` (m, from 0); ``station`` takes them all on the arc below
        that station, ends included (the curvature steps at a station)."""
        md = np.asarray(md, dtype=float)
        tvd, cos_i, sin2, bend, curv2 = (np.empty(len(md)) for _ in range(5))
        last = len(self.md) - 1
        for index, s in enumerate(md):
            j = self.station_before(s) if station is None else station
            if j == last:  # straight on along the last tangent
                tangent, change = self.tangents[last], np.zeros(3)
                position = self.positions[last] + (s - self.md[last]) * tangent
            else:
                length, beta = self.md[j + 1] - self.md[j], self.doglegs[j]
                t1, t2 = self.tangents[j], self.tangents[j + 1]
                f = (s - self.md[j]) / length
                if beta > 1e-12:
                    sin_beta = math.sin(beta)
                    tangent = (math.sin((1 - f) * beta) * t1 + math.sin(f * beta) * t2) / sin_beta
                    change = beta / length * (-math.cos((1 - f) * beta) * t1 + math.cos(f * beta) * t2) / sin_beta
                    position = self.positions[j] + length / (beta * sin_beta) * (
                        (math.cos((1 - f) * beta) - math.cos(beta)) * t1 + (1 - math.cos(f * beta)) * t2)
                else:
                    tangent, change = t1, np.zeros(3)
                    position = self.positions[j] + (s - self.md[j]) * t1
            tvd[index], cos_i[index] = position[2], tangent[2]
            sin2[index] = max(0.0, 1.0 - tangent[2] ** 2)
            bend[index], curv2[index] = change[2], float(change @ change)
        return PathTerms(md, tvd, cos_i, sin2, bend, curv2)


def well_path_from(params: Mapping[str, Value]) -> WellPath:
    return WellPath(params["wellbore.survey_md"], params["wellbore.survey_inclination"],  # type: ignore[arg-type]
                    params["wellbore.survey_azimuth"])


@dataclass(frozen=True)
class WallFriction:
    """Wall-friction coefficients at a set of measured depths (cased above the shoe, open hole below)."""

    static: np.ndarray
    kinetic: np.ndarray


def wall_friction_at(params: Mapping[str, Value], md: np.ndarray) -> WallFriction:
    cased = np.asarray(md) < float(params["wellbore.casing_shoe_depth"])
    static = np.where(cased, float(params["wellbore.cased_static_friction"]),
                      float(params["wellbore.open_hole_static_friction"]))
    kinetic = np.where(cased, float(params["wellbore.cased_kinetic_friction"]),
                       float(params["wellbore.open_hole_kinetic_friction"]))
    return WallFriction(static, kinetic)


def normal_force_terms(params: Mapping[str, Value], terms: PathTerms, weight_per_length: float
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(w^2 sin^2 theta, w g.dt/ds, kappa^2) per point: n^2 = a + 2 b T + c T^2 (``kernel.normal_force``).
    ``weight_only`` keeps the weight term alone (n = w sin theta)."""
    a = weight_per_length ** 2 * terms.sin2_inclination
    if params["wellbore.normal_force"] == "weight_only":
        return a, np.zeros_like(a), np.zeros_like(a)
    return a, weight_per_length * terms.gravity_bend, terms.curvature2.copy()


PULL_OUT, SLACK_OFF, ROTATING = 1.0, -1.0, 0.0  # the sign of the axial drag going up the string
TORQUE_AND_DRAG_STEP = 1.0  # m at most between the points of the torque-and-drag integration


@dataclass(frozen=True)
class StringSection:
    """A stretch of the string for torque and drag: its measured depths, weight per metre and contact radius."""

    top: float                # m MD
    bottom: float             # m MD
    weight_per_length: float  # buoyant, N/m
    contact_radius: float     # m


@dataclass(frozen=True)
class DragProfile:
    """One soft-string torque-and-drag case, off bottom (no weight on the bit)."""

    md: np.ndarray        # m, from the surface to the bit
    tension: np.ndarray   # N at each md
    torque: np.ndarray    # N m at each md: what turning the string below it against the wall takes
    hook_load: float      # the tension at the surface, N

    @property
    def surface_torque(self) -> float:
        """The torque that turns the whole string against the wall, N m."""
        return float(self.torque[0])


def drag_profile(params: Mapping[str, Value], path: WellPath, sections: Sequence[StringSection], axial: float,
                 static_torque: bool = False) -> DragProfile:
    """Tension and torque from the bit up with the axial drag ``axial`` (PULL_OUT, SLACK_OFF or ROTATING at
    the kinetic coefficient) and the torque at the kinetic coefficient (the static one for break-off)."""
    breaks = set(path.md.tolist()) | {float(params["wellbore.casing_shoe_depth"])}
    stretches: list[tuple[float, float, StringSection]] = []
    for section in sections:
        inner = sorted(b for b in breaks if section.top < b < section.bottom)
        edges = [section.top, *inner, section.bottom]
        stretches += [(top, bottom, section) for top, bottom in zip(edges[:-1], edges[1:])]
    tension, torque = 0.0, 0.0
    mds, tensions, torques = [], [], []
    for top, bottom, section in reversed(stretches):
        steps = max(1, math.ceil((bottom - top) / TORQUE_AND_DRAG_STEP))
        md = np.linspace(top, bottom, 2 * steps + 1)
        middle = 0.5 * (top + bottom)  # a stretch lies within one survey interval, cased or open
        terms = path.terms(md, path.station_before(middle))
        friction = wall_friction_at(params, np.full(len(md), middle))
        weight, bend, curvature = normal_force_terms(params, terms, section.weight_per_length)
        kinetic = friction.kinetic
        profile, added = np.empty(steps + 1), np.empty(steps + 1)
        kernel.soft_string(section.weight_per_length * terms.cos_inclination, weight, bend, curvature,
                           axial * kinetic, (friction.static if static_torque else kinetic) * section.contact_radius,
                           (bottom - top) / steps, tension, profile, added)
        tension = float(profile[0])
        mds.append(md[::2])
        tensions.append(profile)
        torques.append(torque + added)
        torque += float(added[0])
    return DragProfile(np.concatenate(mds[::-1]), np.concatenate(tensions[::-1]), np.concatenate(torques[::-1]),
                       tension)


@dataclass(frozen=True)
class TorqueAndDrag:
    """The soft-string torque-and-drag summary of a well, off bottom."""

    rotating_torque: float      # turning off bottom at the kinetic coefficient, N m
    break_off_torque: float     # tau_s: what frees the whole string from rest (static coefficient), N m
    pick_up: float              # hook load pulling out, N
    slack_off: float            # hook load running in, N
    rotating_hook_load: float   # hook load rotating off bottom (no axial drag), N
    compressed_bends: list[tuple[float, float]]  # MD ranges (m) in compression over a curved section, slacking off


def torque_and_drag(params: Mapping[str, Value], path: WellPath, sections: Sequence[StringSection]) -> TorqueAndDrag:
    rotating = drag_profile(params, path, sections, ROTATING)
    slack = drag_profile(params, path, sections, SLACK_OFF)
    curved = path.terms(slack.md).curvature2 > 0.0
    compressed = np.flatnonzero(curved & (slack.tension < 0.0))
    ranges: list[tuple[float, float]] = []
    for index in compressed.tolist():
        if ranges and index - 1 == ranges[-1][2]:
            ranges[-1] = (ranges[-1][0], float(slack.md[index]), index)
        else:
            ranges.append((float(slack.md[index]), float(slack.md[index]), index))
    return TorqueAndDrag(
        rotating_torque=rotating.surface_torque,
        break_off_torque=drag_profile(params, path, sections, ROTATING, static_torque=True).surface_torque,
        pick_up=drag_profile(params, path, sections, PULL_OUT).hook_load, slack_off=slack.hook_load,
        rotating_hook_load=rotating.hook_load, compressed_bends=[(top, bottom) for top, bottom, _ in ranges])
