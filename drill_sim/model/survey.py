"""Survey stations of a well and what makes them unusable (docs/wellbore.md); plain Python, so the parameter table
can check a survey without loading numpy."""
from __future__ import annotations

import math
from collections.abc import Sequence

MAX_DOGLEG_SEVERITY = 30.0  # deg per 30 m: sharper bends cannot be drilled
DOGLEG_LENGTH = 30.0        # m, the length dogleg severity is quoted over


def dogleg_angle(inclination_1: float, azimuth_1: float, inclination_2: float, azimuth_2: float) -> float:
    """The angle (rad) between the tangents of two stations (angles in rad)."""
    cosine = (math.cos(inclination_1) * math.cos(inclination_2)
              + math.sin(inclination_1) * math.sin(inclination_2) * math.cos(azimuth_2 - azimuth_1))
    return math.acos(min(1.0, max(-1.0, cosine)))


def survey_problem(md: Sequence[float], inclination: Sequence[float], azimuth: Sequence[float]) -> tuple[str, str] | None:
    """What makes a survey unusable, as (parameter name, reason naming the station), or None.

    Stations are numbered from 1 as in a survey listing; angles in degrees."""
    if not (len(md) == len(inclination) == len(azimuth)):
        return ("wellbore.survey_md", f"the survey arrays differ in length (survey_md {len(md)}, survey_inclination "
                                      f"{len(inclination)}, survey_azimuth {len(azimuth)} stations)")
    if not md:
        return None
    if md[0] != 0.0:
        return ("wellbore.survey_md", f"station 1 is at MD {md[0]:g} m: the survey starts at MD 0 (the surface)")
    for number in range(2, len(md) + 1):
        previous, here = md[number - 2], md[number - 1]
        if here <= previous:
            return ("wellbore.survey_md", f"station {number} (MD {here:g} m) is not deeper than station {number - 1} "
                                          f"(MD {previous:g} m): measured depth must increase")
        angle = dogleg_angle(*(math.radians(a) for a in (inclination[number - 2], azimuth[number - 2],
                                                           inclination[number - 1], azimuth[number - 1])))
        severity = math.degrees(angle) * DOGLEG_LENGTH / (here - previous)
        if severity > MAX_DOGLEG_SEVERITY:
            return ("wellbore.survey_inclination",
                    f"station {number} (MD {here:g} m): a dogleg of {severity:.4g} deg/30 m from station {number - 1} "
                    f"cannot be drilled (at most {MAX_DOGLEG_SEVERITY:g} deg/30 m)")
    return None
