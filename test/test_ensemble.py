"""The ensemble kernel equals single runs member by member, whatever members share its ensemble."""
from __future__ import annotations

import numpy as np
from helpers import config

from drill_sim.config import load_params
from drill_sim.model.ensemble import Ensemble
from drill_sim.model.kernel import STICK
from drill_sim.model.metrics import stick_fraction, stick_slip_severity
from drill_sim.model.simulation import Simulation

CASES = [
    ["surface.rpm=60"],                                                  # stick-slip
    ["surface.rpm=180"],                                                 # no stick
    ["surface.rpm=60", "surface.wob=100000", "bit.wear_flat_length_per_blade=1.0e-3"],  # bouncing
    ["surface.rpm=90", "rock.intrinsic_specific_energy=90e6"],
    ["surface.rpm=40", "surface.wob=40000"],                             # below the wear-flat capacity
    ["surface.rpm=60", "top_drive.model=pi"],
    ["surface.rpm=120", "string.torsional_damping=50", "string.axial_damping=2e4"],
    ["surface.rpm=70", "sim.initial_state=rest", "bit.blades=4"],
    ["surface.rpm=60", "string.pipe_length=2000"],                       # another time step
    ["surface.rpm=60", "string.model=distributed"],                      # the wave-carrying pipe
    ["surface.rpm=90", "string.model=distributed", "string.pipe_torsional_damping=2"],
]


def single_statistics(params, samples, start):
    rows = Simulation(params).run(samples)[start:]
    return {"severity": stick_slip_severity(rows["angular_velocity"]),
            "stick": stick_fraction(rows["mode"] == STICK),
            "torque": np.mean(rows["torque"]), "rate": np.mean(rows["rate_of_penetration"])}


def test_members_equal_their_single_runs_alone_or_together():
    param_sets = [load_params(config("default.yaml"), case) for case in CASES]
    samples, start = 3000, 1000
    together = Ensemble(param_sets).statistics(samples, start)
    alone = Ensemble(param_sets[-3:][::-1]).statistics(samples, start)
    for member, params in enumerate(param_sets):
        single = single_statistics(params, samples, start)
        mean = together.speed_sum[member] / together.count[member]
        assert together.count[member] == samples - start
        severity = (together.speed_max[member] - together.speed_min[member]) / (2 * mean)
        np.testing.assert_allclose(severity, single["severity"], rtol=1e-12, err_msg=str(CASES[member]))
        assert together.stuck[member] / together.count[member] == single["stick"], CASES[member]
        np.testing.assert_allclose(together.torque_sum[member] / (samples - start), single["torque"], rtol=1e-12)
        np.testing.assert_allclose(together.rate_sum[member] / (samples - start), single["rate"], rtol=1e-12)
    # the same members in another ensemble, in another order, give the same sums to the bit
    for position, member in enumerate(range(len(CASES) - 1, len(CASES) - 4, -1)):
        assert alone.torque_sum[position] == together.torque_sum[member]
        assert alone.speed_max[position] == together.speed_max[member]
    # the cases really differ: stick in some, none in others
    assert together.stuck[0] > 0 and together.stuck[1] == 0


def test_deviated_wells_in_an_ensemble_equal_their_single_runs():
    """Wall friction rides in the members' pipe rows: a sweep over friction factors is single runs side by side."""
    param_sets = [load_params(config("well_a.yaml"), []), load_params(config("well_b.yaml"), []),
                  load_params(config("well_a.yaml"), ["wellbore.friction_law=exponential",
                                                      "wellbore.open_hole_static_friction=0.35"])]
    samples, start = 2000, 500
    together = Ensemble(param_sets).statistics(samples, start)
    for member, params in enumerate(param_sets):
        single = single_statistics(params, samples, start)
        assert together.stuck[member] / together.count[member] == single["stick"]
        mean = together.speed_sum[member] / together.count[member]
        severity = (together.speed_max[member] - together.speed_min[member]) / (2 * mean)
        np.testing.assert_allclose(severity, single["severity"], rtol=1e-12)
    assert together.stuck[0] > 0 and together.stuck[1] > 0  # off-bottom stick-slip from the drag alone
