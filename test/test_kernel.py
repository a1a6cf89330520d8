"""The one compiled kernel: the same numbers without the compiler, the compile cache where the package
is read-only, and no second copy of the equations in the tree."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys

import numpy as np
from helpers import ROOT, cli_env, config

from drill_sim.config import load_params
from drill_sim.model.simulation import Simulation

CASES = (("default.yaml", ["surface.rpm=60"]),
         ("default.yaml", ["string.model=distributed", "string.pipe_torsional_damping=1",
                           "string.pipe_axial_damping=20", "surface.rpm=90"]),
         ("default.yaml", ["top_drive.model=pi", "sim.initial_state=rest"]),
         # wall friction, coupled and exponential, with the BHA sliding down while the string breaks off
         ("well_a.yaml", ["wellbore.friction_law=exponential", "surface.wob=30000", "sim.initial_state=rest"]),
         ("well_b.yaml", []))
SCRIPT = """
import sys
import numpy as np
from drill_sim.config import load_params
from drill_sim.model.simulation import Simulation
for name, case in {cases!r}:
    rows = Simulation(load_params({config!r} + "/" + name, case)).run(150)
    sys.stdout.write(repr([float(x) for x in np.concatenate([rows[n] for n in rows.dtype.names])]) + "\\n")
"""


def test_the_kernel_without_the_compiler_gives_the_same_numbers():
    script = SCRIPT.format(cases=CASES, config=str(config("")).rstrip("/"))
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=600,
                            env=cli_env(NUMBA_DISABLE_JIT="1"))
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert len(lines) == len(CASES)
    for (name, case), line in zip(CASES, lines):
        rows = Simulation(load_params(config(name), case)).run(150)
        compiled = np.concatenate([rows[n] for n in rows.dtype.names])
        plain = np.array(eval(line, {"inf": np.inf, "nan": np.nan}))
        np.testing.assert_array_equal(plain, compiled, err_msg=str(case))


RUN = """
import drill_sim
from drill_sim.config import load_params
from drill_sim.model import kernel
from drill_sim.model.simulation import Simulation
print("cached before:", kernel.compiled(kernel.run_samples))
rows = Simulation(load_params(None, [])).run(50)
print("cached after:", kernel.compiled(kernel.run_samples))
print(drill_sim.__file__, repr(float(rows["torque"][-1])))
"""


def run_read_only(tmp_path, *argv: str, **env: str) -> subprocess.CompletedProcess:
    """RUN (or ``python ARGV``) with the package on a read-only bind mount, as after a colcon install
    into a system prefix."""
    package = tmp_path / "pkg"
    program = " ".join(argv) if argv else f"-c '{RUN}'"
    command = (f"mount --bind -o ro {package} {package} && exec {sys.executable} {program}")
    environment = cli_env(PYTHONPATH=str(package), HOME=str(tmp_path / "home"),
                          XDG_CACHE_HOME=str(tmp_path / "home" / ".cache"), NUMBA_DEBUG_CACHE="1", **env)
    if "NUMBA_CACHE_DIR" not in env:
        environment.pop("NUMBA_CACHE_DIR", None)
    return subprocess.run(["unshare", "--mount", "sh", "-c", command], capture_output=True, text=True,
                          env=environment, timeout=600, cwd=tmp_path)


def test_the_compile_cache_falls_back_to_a_user_directory_when_the_package_is_read_only(tmp_path):
    package = tmp_path / "pkg"
    for name in ("drill_sim", "msg_adapters"):
        shutil.copytree(ROOT / name, package / name, ignore=shutil.ignore_patterns("__pycache__"))
    cold = run_read_only(tmp_path)
    assert cold.returncode == 0, cold.stderr
    assert cold.stdout.splitlines()[-1].startswith(str(package / "drill_sim"))  # the read-only copy ran
    assert "data saved to" in cold.stdout
    assert "cached before: False" in cold.stdout and "cached after: True" in cold.stdout
    user_cache = list((tmp_path / "home" / ".cache" / "numba").rglob("kernel.*.nbi"))
    assert user_cache, "no compiled kernel in the user cache"
    assert not list(package.rglob("*.nbi"))
    warm = run_read_only(tmp_path)
    assert warm.returncode == 0, warm.stderr
    assert "data loaded from" in warm.stdout and "data saved to" not in warm.stdout
    assert "cached before: True" in warm.stdout
    assert warm.stdout.splitlines()[-1] == cold.stdout.splitlines()[-1]
    # NUMBA_CACHE_DIR, when set, is where the cache goes; a run that has to compile says so, once
    chosen = tmp_path / "chosen"
    simulate = ("-m", "drill_sim.cli", "simulate", "--duration", "0.5", "-o")
    explicit = run_read_only(tmp_path, *simulate, "cold_run", NUMBA_CACHE_DIR=str(chosen))
    assert explicit.returncode == 0, explicit.stderr
    assert list(chosen.rglob("kernel.*.nbi"))
    assert "compiling the model kernel" in explicit.stderr
    again = run_read_only(tmp_path, *simulate, "warm_run", NUMBA_CACHE_DIR=str(chosen))
    assert again.returncode == 0, again.stderr
    assert "compiling" not in again.stderr and "data loaded from" in again.stdout


def test_one_source_of_the_equations():
    """The bit-rock laws and the string equations are written in kernel.py and nowhere else."""
    laws = [re.compile(p) for p in (r"cutting_weight_per_depth\s*\*\s*d\b", r"string_torque\s*-\s*t\b",
                                    r"v_free\s*=", r"omega_new\s*=")]
    for path in list((ROOT / "drill_sim").rglob("*.py")) + list((ROOT / "msg_adapters").rglob("*.py")):
        if path.name == "kernel.py":
            continue
        text = path.read_text()
        for law in laws:
            assert not law.search(text), (path, law.pattern)
    kernel = (ROOT / "drill_sim" / "model" / "kernel.py").read_text()
    assert kernel.count("def bit_step(") == 1 and "JIT = dict(cache=True" in kernel
    assert os.path.exists(ROOT / "drill_sim" / "model" / "kernel.py")
