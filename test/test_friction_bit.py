"""The rubbing bit (bit.model: friction) and the lumped spring's own damping (string.internal_damping) against
numbers worked by hand (docs/fit.md): the friction laws' torque r_f mu(Omega) W while it turns, the break-free
torque r_f mu_s W, and the free decay of the string's first mode at c_i / (2 I)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from drill_sim.config import load_params
from drill_sim.model.simulation import Simulation

RIG = ["bit.model=friction", "bit.friction_radius=0.05", "bit.static_friction=0.5", "bit.kinetic_friction=0.25",
       "bit.friction_velocity=3.0", "string.inertia=0.002", "string.torsional_stiffness=1.5", "surface.wob=100",
       "sim.publish_rate=1000"]


def rows(overrides: list[str], samples: int):
    return Simulation(load_params(None, [*RIG, *overrides])).run(samples)


@pytest.mark.parametrize("law,mu", [
    # at 60 rpm (2 pi rad/s) with mu_s 0.5, mu_k 0.25, omega_c 3 rad/s, by hand
    ("coulomb", 0.25),
    ("exponential", 0.25 + 0.25 * math.exp(-2.0 * math.pi / 3.0)),
    ("stribeck", 0.25 + 0.25 * math.exp(-(2.0 * math.pi / 3.0) ** 2)),
])
def test_turning_at_a_steady_speed_the_bit_holds_r_f_mu_of_omega_w(law, mu):
    """Started turning steadily at 60 rpm (no perturbation), the rubbing bit's torque every sample is
    r_f mu(Omega) W = 0.05 m x mu x 100 N, and the spring carries it (the surface torque)."""
    out = rows([f"bit.friction_law={law}", "surface.rpm=60", "sim.perturbation=0", "string.internal_damping=0"], 200)
    expected = 0.05 * mu * 100.0
    assert np.allclose(out["torque"], expected, rtol=1e-9, atol=0.0), (law, out["torque"][:3], expected)
    assert np.allclose(out["surface_torque"], expected, rtol=1e-6)
    assert np.all(out["rate_of_penetration"] == 0.0) and np.all(out["depth"] == 0.0)  # it cuts nothing


def test_at_rest_it_breaks_free_when_the_spring_reaches_r_f_mu_s_w():
    """From rest the top turns at 6 rpm: the spring winds up at 0.2 pi rad/s x 1.5 N m/rad while the bit holds,
    and the bit moves first when the spring's torque passes r_f mu_s W = 0.05 x 0.5 x 100 = 2.5 N m, that is
    after 2.5 / (1.5 x 0.2 pi) = 2.653 s."""
    out = rows(["bit.friction_law=exponential", "surface.rpm=6", "sim.initial_state=rest"], 4000)
    moving = np.flatnonzero(out["angular_velocity"] > 0.0)
    assert len(moving) and np.all(out["angular_velocity"][: moving[0]] == 0.0)
    first = moving[0]
    assert out["surface_torque"][first - 1] <= 2.5 < out["surface_torque"][first] + 1.5 * 0.2 * math.pi * 1e-3
    assert out["time"][first] == pytest.approx(2.5 / (1.5 * 0.2 * math.pi), abs=2e-3)
    # stuck, the bit holds the spring (its torque read within the step, the spring's after it: one step's wind-up)
    assert np.allclose(out["torque"][: first], out["surface_torque"][: first], rtol=0.0, atol=1e-4)


def test_the_springs_own_damping_makes_the_first_mode_decay_at_c_i_over_2_i():
    """Turning at 60 rpm on a Coulomb bit (a constant torque) with the bit's speed started 10 % high, the speed's
    deviation rings at the string's first mode and decays as exp(-c_i t / (2 I)): c_i = 0.005 N m s/rad on
    I = 0.002 kg m^2 is 1.25 per second, by hand; the peaks' log-linear fit gives it within 1 %."""
    out = rows(["bit.friction_law=coulomb", "surface.rpm=60", "sim.perturbation=0.1", "string.internal_damping=0.005",
                "sim.time_step=1e-5"], 3000)
    deviation = out["angular_velocity"] - 2.0 * math.pi
    assert np.all(out["angular_velocity"] > 0.0)  # it never sticks: a free decay
    peaks = [i for i in range(1, len(deviation) - 1) if deviation[i - 1] < deviation[i] >= deviation[i + 1]
             and deviation[i] > 0.0]
    slope = np.polyfit(out["time"][peaks], np.log(deviation[peaks]), 1)[0]
    assert -slope == pytest.approx(0.005 / (2 * 0.002), rel=0.01)
    period = np.mean(np.diff(out["time"][peaks]))
    damped = math.sqrt(1.5 / 0.002 - (0.005 / (2 * 0.002)) ** 2)  # sqrt(C/I - (c_i / 2 I)^2), rad/s
    assert period == pytest.approx(2 * math.pi / damped, rel=0.01)


def test_the_defaults_leave_the_papers_bit_and_string():
    """bit.model rgd and string.internal_damping 0 by default: default.yaml's first samples are those of the
    string with internal damping explicitly 0 and the bit's friction parameters anywhere."""
    plain = Simulation(load_params(None, [])).run(300)
    other = Simulation(load_params(None, ["string.internal_damping=0", "bit.static_friction=0.9",
                                          "bit.friction_law=stribeck"])).run(300)
    assert np.array_equal(plain["torque"], other["torque"]) and np.array_equal(plain["depth"], other["depth"])
