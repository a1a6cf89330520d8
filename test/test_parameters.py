"""The parameter table, its validation, and the lumped parameters of the default geometry."""
from __future__ import annotations

import math

import pytest
from helpers import config

from drill_sim.config import load_params
from drill_sim.model.lumped import (
    RPM_TO_RAD_S,
    axial_critical_speed,
    bit_rock_from,
    characteristic_time,
    dimensionless_groups,
    drillstring_from,
)
from drill_sim.model.parameters import (
    PARAMETERS,
    SPECS,
    ParameterError,
    defaults,
    resolve,
    validate_value,
)


def test_lumped_parameters_of_the_default_geometry_by_hand():
    params = load_params(config("default.yaml"))
    string = drillstring_from(params)
    # 5" pipe, 4.276" bore, 1000 m; 6 3/4" x 2.81" collars, 200 m; steel 7850 kg/m^3, G = 79 GPa.
    j_pipe = math.pi / 2 * (0.0635 ** 4 - 0.0543 ** 4)
    j_bha = math.pi / 2 * (0.085725 ** 4 - 0.0357 ** 4)
    a_pipe = math.pi * (0.0635 ** 2 - 0.0543 ** 2)
    a_bha = math.pi * (0.085725 ** 2 - 0.0357 ** 2)
    assert j_pipe == pytest.approx(1.18838e-5, rel=1e-5)
    assert string.torsional_stiffness == pytest.approx(79e9 * j_pipe / 1000, rel=1e-12)
    assert string.torsional_stiffness == pytest.approx(938.82, rel=1e-5)
    assert string.bha_inertia == pytest.approx(7850 * j_bha * 200, rel=1e-12)
    assert string.bha_inertia == pytest.approx(129.177, rel=1e-5)
    assert string.bha_mass == pytest.approx(7850 * a_bha * 200, rel=1e-12)
    assert string.bha_mass == pytest.approx(29960.2, rel=1e-5)
    steel_weight = 7850 * 9.80665 * (a_pipe * 1000 + a_bha * 200)
    assert string.submerged_weight == pytest.approx(steel_weight * (1 - 1200 / 7850), rel=1e-12)
    assert string.pipe_impedance == pytest.approx(j_pipe * math.sqrt(79e9 * 7850), rel=1e-12)
    assert characteristic_time(string) == pytest.approx(0.3709, abs=5e-5)


def test_default_groups_and_axial_bound_match_the_issue():
    params = load_params(config("default.yaml"))
    string = drillstring_from(params)
    bit = bit_rock_from(params)
    groups = dimensionless_groups(bit, string, 80000.0, 60 * RPM_TO_RAD_S)
    assert groups.psi == pytest.approx(17.86, abs=0.01)
    assert axial_critical_speed(groups, characteristic_time(string)) / RPM_TO_RAD_S == pytest.approx(125.6, abs=0.1)


def test_overrides_replace_the_geometry():
    params = resolve({"string.mass": 1000.0, "string.inertia": 50.0, "string.torsional_stiffness": 2000.0,
                      "string.submerged_weight": 3e5})
    string = drillstring_from(params)
    assert (string.bha_mass, string.bha_inertia, string.torsional_stiffness, string.submerged_weight) == (
        1000.0, 50.0, 2000.0, 3e5)


def test_every_default_is_inside_its_own_range():
    for spec in PARAMETERS:
        assert spec.validate(spec.default) == spec.default, spec.name
    assert len(SPECS) == len(PARAMETERS)
    assert resolve({}) == defaults()


@pytest.mark.parametrize("name,value,words", [
    ("bit.radius", -1.0, "out of range"),
    ("bit.blades", 2.5, "an integer"),
    ("bit.radius", "wide", "a number"),
    ("bit.radius", float("nan"), "a number"),
    ("sim.initial_state", "moving", "one of steady, rest"),
    ("bit.colour", 1.0, "unknown parameter"),
    ("rock.friction_coefficient", True, "a number"),
])
def test_bad_values_are_refused_with_the_key_and_the_range(name, value, words):
    with pytest.raises(ParameterError) as caught:
        validate_value(name, value)
    assert str(caught.value).startswith(f"{name}: ")
    assert words in str(caught.value)


def test_cross_checks():
    with pytest.raises(ParameterError, match="string.pipe_inner_diameter: must be smaller"):
        resolve({"string.pipe_inner_diameter": 0.2})
    with pytest.raises(ParameterError, match="surface.rpm: must not exceed limits.max_rpm"):
        resolve({"surface.rpm": 500.0})


def test_runtime_flags_follow_the_design():
    runtime = {spec.name for spec in PARAMETERS if spec.runtime}
    assert {"rock.intrinsic_specific_energy", "rock.contact_stress", "rock.friction_coefficient",
            "surface.rpm", "surface.wob"} <= runtime
    assert not runtime & {"bit.blades", "bit.radius", "sim.time_step", "string.pipe_length"}
