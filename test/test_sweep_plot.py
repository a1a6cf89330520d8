"""`drill_sim sweep` against single runs, the default stability map, and `drill_sim plot` on every bag source."""
from __future__ import annotations

import csv
import signal
import subprocess
import time

import numpy as np
import pytest
from helpers import cli_env, config
from matplotlib.image import imread
from ros_helpers import NodeProcess

from drill_sim.config import load_params
from drill_sim.model.metrics import stick_fraction, stick_slip_severity
from drill_sim.model.simulation import Simulation
from drill_sim.model.stepper import STICK

DURATION = 30.0


def tool(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(list(args), capture_output=True, text=True, env=cli_env(), timeout=300)


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "map"
    result = tool("drill_sim", "sweep", "--params", str(config("default.yaml")), "--rpm", "60:200:4",
                  "--wob", "60000:100000:3", "--duration", str(DURATION), "-o", str(out))
    assert result.returncode == 0, result.stderr
    with (out / "sweep.csv").open() as stream:
        rows = list(csv.DictReader(stream))
    return out, rows


def test_sweep_rows_equal_single_runs_of_the_same_cases(sweep):
    _, rows = sweep
    assert len(rows) == 12
    assert sorted({float(r["rpm"]) for r in rows}) == pytest.approx([60.0, 106.6667, 153.3333, 200.0], rel=1e-5)
    for row in rows:
        params = load_params(config("default.yaml"), [f"surface.rpm={row['rpm']}", f"surface.wob={row['wob']}"])
        sim = Simulation(params)
        samples = sim.run(round(DURATION * sim.publish_rate))
        tail = samples[len(samples) // 2:]
        expected = {
            "severity": stick_slip_severity(tail["angular_velocity"]),
            "stick_fraction": stick_fraction(tail["mode"] == STICK),
            "mean_bit_rpm": np.mean(tail["angular_velocity"]) * 60 / (2 * np.pi),
            "mean_rop_m_per_h": np.mean(tail["rate_of_penetration"]) * 3600,
            "mean_torque": np.mean(tail["torque"]),
            "mean_depth_of_cut": np.mean(tail["depth_of_cut"]),
        }
        for name, value in expected.items():
            assert float(row[name]) == pytest.approx(value, rel=1e-6, abs=1e-9), (row["rpm"], row["wob"], name)


def test_default_map_has_stick_slip_at_60_rpm_and_none_at_200(sweep):
    out, rows = sweep
    by_point = {(float(r["rpm"]), float(r["wob"])): r for r in rows}
    assert float(by_point[(60.0, 80000.0)]["stick_fraction"]) > 0.1
    assert float(by_point[(60.0, 80000.0)]["severity"]) > 1.0
    assert float(by_point[(200.0, 80000.0)]["stick_fraction"]) == 0.0
    assert float(by_point[(200.0, 80000.0)]["severity"]) < 0.3
    image = imread(out / "sweep.png")
    assert image.shape[0] > 300 and np.var(image[..., :3]) > 0.01


@pytest.mark.parametrize("ranges,words", [
    (["--rpm", "5:1:0", "--wob", "60000:80000:2"], "--rpm 5:1:0: expected A < B"),
    (["--rpm", "40:200:9", "--wob", "heavy:80000:2"], "--wob heavy:80000:2: expected A:B:N"),
    (["--rpm", "40:900:3", "--wob", "60000:80000:2"], "surface.rpm: must not exceed limits.max_rpm (400)"),
    (["--rpm", "40:200:3", "--wob", "60000:80000:2", "--param", "bit.colour=1:2:2"], "--param bit.colour=1:2:2"),
])
def test_bad_ranges_exit_2_with_one_line(tmp_path, ranges, words):
    result = tool("drill_sim", "sweep", *ranges, "--duration", "1", "-o", str(tmp_path / "x"))
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and words in result.stderr and "Traceback" not in result.stderr


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    """One bag of each source: simulate, the live node, drill_sim_record of the live node."""
    tmp = tmp_path_factory.mktemp("plot_bags")
    assert tool("drill_sim", "simulate", "--duration", "20", "-o", str(tmp / "simulate"), "--quiet").returncode == 0
    recorder = subprocess.Popen(["drill_sim_record", "-o", str(tmp / "record"), "--all"], env=cli_env(),
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    node = NodeProcess(tmp, "sim.real_time_factor:=10.0", f"record.path:={tmp / 'node'}")
    time.sleep(4.0)
    assert node.stop() == 0
    recorder.send_signal(signal.SIGINT)
    assert recorder.wait(timeout=30) == 0
    return tmp


@pytest.mark.parametrize("source", ["simulate", "node", "record"])
def test_plot_writes_a_png_of_the_requested_size_that_is_not_blank(bags, source, tmp_path):
    png = tmp_path / f"{source}.png"
    result = tool("drill_sim", "plot", str(bags / source), "-o", str(png), "--size", "1200x800")
    assert result.returncode == 0, result.stderr
    image = imread(png)
    assert image.shape[:2] == (800, 1200)
    assert np.var(image[..., :3]) > 0.005


def test_plot_crops_and_limits_panels(bags, tmp_path):
    png = tmp_path / "crop.png"
    result = tool("drill_sim", "plot", str(bags / "simulate"), "-o", str(png), "--start", "5", "--end", "10",
                  "--topics", "speed", "mode", "--size", "800x400")
    assert result.returncode == 0, result.stderr
    assert "501 samples" in result.stdout  # 5.00 to 10.00 s, both ends included
    assert imread(png).shape[:2] == (400, 800)
    bad = tool("drill_sim", "plot", str(bags / "simulate"), "-o", str(png), "--topics", "pressure")
    assert bad.returncode == 2 and "--topics pressure" in bad.stderr
