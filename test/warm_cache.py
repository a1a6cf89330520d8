"""Compiles the model kernel into the package's compile cache before the suite's workers need it (conftest.py
starts it once per run), so that no two processes compile it at the same time: each would take half a
minute of a core, and a test's node would wait for it."""
from drill_sim.config import load_params
from drill_sim.model.ensemble import Ensemble
from drill_sim.model.simulation import Simulation

if __name__ == "__main__":
    params = load_params(None, [])
    Simulation(params).run(50)
    Ensemble([params, params]).statistics(50, 0)
    from drill_sim.tools.fit import compile_ensemble_samples

    compile_ensemble_samples(params)
