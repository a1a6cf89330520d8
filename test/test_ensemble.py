"""The vectorised ensemble equals the single-trajectory stepper, member by member."""
from __future__ import annotations

import numpy as np
from helpers import config

from drill_sim.config import load_params
from drill_sim.model.ensemble import Ensemble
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
]


def test_eight_different_cases_equal_their_single_runs_for_60_s():
    dt = Simulation(load_params(config("default.yaml"))).stepper.dt
    param_sets = [load_params(config("default.yaml"), case + [f"sim.time_step={dt!r}"]) for case in CASES]
    ensemble = Ensemble(param_sets)
    out = ensemble.run(6000)
    assert ensemble.dt == dt
    for member, params in enumerate(param_sets):
        sim = Simulation(params)
        assert sim.stepper.dt == dt
        rows = sim.run(6000)
        for name in ("torque", "weight", "angular_velocity", "depth_of_cut", "rate_of_penetration", "depth",
                     "surface_torque", "surface_speed"):
            np.testing.assert_allclose(out[name][:, member], rows[name], rtol=1e-9, atol=1e-12,
                                       err_msg=f"{CASES[member]} {name}")
        np.testing.assert_array_equal(out["mode"][:, member], rows["mode"])
    # the cases really differ: stick in some, none in others, a bounce in one
    assert (out["mode"][:, 0] == 1).any() and not (out["mode"][-2000:, 1] == 1).any()
    assert (out["rate_of_penetration"][:, 2] < 0).any()
