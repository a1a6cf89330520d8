"""The rig's file formats: export to CSV and LAS read back with the csv module and lasio, a rig's log
driving a run, and a log imported as a bag that exports the same values."""
from __future__ import annotations

import csv
import time
from datetime import datetime, timedelta

import lasio
import numpy as np
import pytest
from helpers import config, drill_sim, start

from drill_sim.bags.simulation_bag import read_run, read_samples
from drill_sim.model.lumped import RPM_TO_RAD_S


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """20 s of the rpm-step scenario on the default case, as simulate writes it."""
    bag = tmp_path_factory.mktemp("formats") / "run"
    result = drill_sim("simulate", "--params", str(config("default.yaml")), "--duration", "20", "-o", str(bag), "--quiet")
    assert result.returncode == 0, result.stderr
    return bag, read_samples(bag).rows


def test_csv_has_names_with_units_utc_milliseconds_and_the_bags_values(run, tmp_path):
    bag, rows = run
    out = tmp_path / "run.csv"
    result = drill_sim("export", str(bag), "-o", str(out), "--rate", "10", "--start-time", "2026-12-01T08:00:00Z")
    assert result.returncode == 0, result.stderr
    with open(out) as file:
        table = list(csv.reader(file))
    header, body = table[0], table[1:]
    assert header[:5] == ["time_utc", "sim_time [s]", "bit_depth [m]", "surface_rpm [rpm]", "bit_rpm [rpm]"]
    assert "wob [N]" in header and "rop [m/h]" in header and "severity" in header
    picked = rows[9::10]  # one row in ten at 100 Hz
    assert len(body) == len(picked) == 200
    column = {name: [float(row[i]) for row in body] for i, name in enumerate(header) if i > 0}
    np.testing.assert_array_equal(column["sim_time [s]"], picked["time"])
    np.testing.assert_array_equal(column["wob [N]"], picked["weight"])
    np.testing.assert_allclose(column["bit_rpm [rpm]"], picked["angular_velocity"] * 60 / (2 * np.pi), rtol=1e-15)
    np.testing.assert_allclose(column["rop [m/h]"], picked["rate_of_penetration"] * 3600, rtol=1e-15)
    stamps = [datetime.fromisoformat(row[0]) for row in body]
    assert body[0][0] == "2026-12-01T08:00:00.100Z" and len(body[0][0]) == 24
    assert all(b - a == timedelta(milliseconds=100) for a, b in zip(stamps, stamps[1:]))


def test_las_by_time_and_by_depth_reads_back_with_lasio(run, tmp_path):
    bag, rows = run
    by_time, by_depth = tmp_path / "time.las", tmp_path / "depth.las"
    assert drill_sim("export", str(bag), "-o", str(by_time)).returncode == 0
    las = lasio.read(by_time)
    assert las.version["VERS"].value == 2.0 and las.curves[0].mnemonic == "TIME"
    assert {c.mnemonic: c.unit for c in las.curves}["STOR"] == "N.m" and las.curves["HKLD"].unit == "N"
    np.testing.assert_allclose(las["TIME"], rows["time"], rtol=1e-12)
    np.testing.assert_allclose(las["TQ"], rows["torque"], rtol=1e-11)
    np.testing.assert_allclose(las["SRPM"], rows["surface_speed"] / RPM_TO_RAD_S, rtol=1e-11)
    result = drill_sim("export", str(bag), "-o", str(by_depth), "--index", "depth", "--step", "0.02")
    assert result.returncode == 0, result.stderr
    las = lasio.read(by_depth)
    depth, reached = las["DEPT"], las["BDEP"]
    np.testing.assert_allclose(np.diff(depth), 0.02, atol=1e-9)
    assert np.all(reached >= depth - 1e-12)
    assert depth[0] > 0 and depth[-1] <= rows["depth"].max()
    # each row is the first sample at or past its depth: the sample before it was not there yet
    for level, at in zip(depth, las["TIME"]):
        index = int(np.flatnonzero(np.isclose(rows["time"], at))[0])
        assert rows["depth"][index] >= level - 1e-12 and (index == 0 or rows["depth"][:index].max() < level)


@pytest.mark.parametrize("suffix", [".csv", ".las"])
def test_an_export_imported_as_a_bag_exports_the_same_values(run, tmp_path, suffix):
    bag, rows = run
    first, imported, again = tmp_path / f"first{suffix}", tmp_path / "imported", tmp_path / f"again{suffix}"
    assert drill_sim("export", str(bag), "-o", str(first), "--start-time", "2026-12-01T08:00:00Z").returncode == 0
    result = drill_sim("import", str(first), "-o", str(imported))
    assert result.returncode == 0, result.stderr
    assert "/surface/rpm" in result.stdout and "/bit/weight" in result.stdout
    back = read_samples(imported).rows
    for field in ("surface_speed", "surface_torque", "hook_load", "weight", "torque", "depth", "angular_velocity",
                  "depth_of_cut", "hook_velocity", "severity", "stick_fraction", "mse"):
        finite = np.isfinite(rows[field])  # MSE is inf before the first hole: written empty, read back NaN
        assert np.all(np.isnan(back[field][~finite])), field
        np.testing.assert_allclose(back[field][finite], rows[field][finite], rtol=1e-11, atol=1e-300, err_msg=field)
    summary = drill_sim("summary", str(imported))
    assert summary.returncode == 0 and "nan" not in summary.stdout, summary.stdout + summary.stderr
    assert drill_sim("export", str(imported), "-o", str(again)).returncode == 0
    if suffix == ".csv":
        assert again.read_text().splitlines()[1][:24] == first.read_text().splitlines()[1][:24]  # the same UTC times
    else:  # the UTC time of TIME 0, LAS's DATE, read back from the first export and written again
        assert lasio.read(again).well["DATE"].value == lasio.read(first).well["DATE"].value == "2026-12-01T08:00:00.000Z"


def test_a_rig_log_drives_a_run(tmp_path):
    bag = tmp_path / "driven"
    log = config("logs/connection_restart.csv")
    result = drill_sim("simulate", "--params", str(config("default.yaml")), "--set", "sim.initial_state=rest",
                       "--drive", str(log), "--duration", "60", "-o", str(bag), "--quiet")
    assert result.returncode == 0, result.stderr
    with open(log) as file:
        table = list(csv.reader(file))[1:]
    times = np.array([(datetime.fromisoformat(row[0]) - datetime.fromisoformat(table[0][0])).total_seconds()
                      for row in table])
    rpm = np.array([float(row[1]) for row in table])
    rows = read_samples(bag).rows
    # the surface follows the log's rpm, linearly between its rows (the ideal drive), from sample to sample
    expected = np.interp(rows["time"] - 0.01, times, rpm)
    np.testing.assert_allclose(rows["surface_speed"] / RPM_TO_RAD_S, expected, atol=1e-9)
    hook = [s for s in read_run(bag).setpoints if s.kind == "hook_load"]
    assert hook and hook[-1].value == pytest.approx(float(table[-1][2]) * 1e3, rel=1e-9)


@pytest.mark.parametrize("text,words", [
    ("SRPM,HKLD\n60,390\n", "log.csv: no time column"),
    ("TIME,SRPM [rpm],HKLD [kN]\n0,60,390\n1,sixty,390\n", "log.csv: row 3, column SRPM: 'sixty' is not a number"),
    ("TIME,SRPM [rpm],HKLD [kN]\n0,60,390\n2,60,390\n1,60,390\n", "log.csv: row 4, column TIME: time goes back"),
    ("TIME,SRPM [furlong/s],HKLD [kN]\n0,60,390\n", "log.csv: column SRPM: unit 'furlong/s' unknown"),
    ("TIME,HKLD [kN]\n0,390\n", "log.csv: no surface rpm channel"),
    ("TIME,SRPM [rpm],HKLD [kN]\n0,900,390\n", "log.csv: row 2: rpm setpoint 900 is over its limit 400"),
])
def test_a_bad_log_is_one_line_naming_file_row_and_column(tmp_path, text, words):
    log = tmp_path / "log.csv"
    log.write_text(text)
    result = drill_sim("simulate", "--drive", str(log), "--duration", "1", "-o", str(tmp_path / "out"))
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and words in result.stderr, result.stderr


@pytest.mark.live
def test_a_rig_log_drives_the_live_node_through_the_scenario_driver(tmp_path):
    from ros_helpers import NodeProcess

    bag = tmp_path / "live"
    log = config("logs/connection_restart.csv")
    # the driver first, listening for /clock before the node starts, and the node at factor 3: the log's ramp
    # (4-14 s) then lasts from 1.3 to 4.7 s of wall time after the node's start. At factor 10 it was over after
    # 1.4 s, and on a loaded machine the driver's setpoints were matched to the node only after it (2.3 s once;
    # the driver sends nothing before they are)
    driver = start("drill_sim_scenario", "--drive", str(log), "--until", "40")
    waiting = driver.stderr.readline()
    assert "waiting for /clock" in waiting, waiting + driver.stderr.read()
    node = NodeProcess(tmp_path, "sim.real_time_factor:=3.0", "sim.initial_state:=rest", f"record.path:={bag}")
    try:
        out, err = driver.communicate(timeout=120)
        assert driver.returncode == 0, err
        assert "as seen over topics" in out
    finally:
        if driver.poll() is None:
            driver.kill()
        assert node.stop() == 0, node.output
    with open(log) as file:
        table = list(csv.reader(file))[1:]
    times = np.array([(datetime.fromisoformat(row[0]) - datetime.fromisoformat(table[0][0])).total_seconds()
                      for row in table])
    rpm = np.array([float(row[1]) for row in table])
    applied = [s for s in read_run(bag).setpoints if s.kind == "rpm"]
    assert len(applied) > 10  # the ramp, sample by sample as the driver follows /clock
    for setpoint in applied:  # each on the log's curve, at a moment the driver saw shortly before it applied
        low, high = sorted(np.interp([setpoint.time - 1.0, setpoint.time], times, rpm))
        assert low - 1e-9 <= setpoint.value <= high + 1e-9, (setpoint.time, setpoint.value)


def test_the_export_of_a_fast_live_run_starts_its_utc_when_the_node_started(tmp_path):
    """The node's bag says when its simulated time 0 was (drill_sim.log_start); the export stamps from there. At
    factor 5 the old reckoning, the file's time less the simulated span, put the start before the node existed."""
    from datetime import timezone

    from ros_helpers import NodeProcess

    bag, table = tmp_path / "fast", tmp_path / "fast.csv"
    launched = datetime.now(timezone.utc)
    node = NodeProcess(tmp_path, "sim.real_time_factor:=5.0", f"record.path:={bag}")
    try:
        deadline = time.monotonic() + 90
        while "simulating at real-time factor" not in node.output and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(4.0)  # some 20 simulated s
    finally:
        assert node.stop() == 0, node.output
    stopped = datetime.now(timezone.utc)
    assert drill_sim("export", str(bag), "-o", str(table)).returncode == 0
    with open(table) as file:
        first = next(row for row in list(csv.reader(file))[1:])
    start = datetime.fromisoformat(first[0]) - timedelta(seconds=float(first[1]))
    assert read_samples(bag).rows["time"][-1] > 12.0  # a run five times faster than the wall: the old start was off
    assert launched <= start <= stopped, (launched, start, stopped)


RIG_STYLE = ("Date Time,Rotary RPM (rpm),Weight on Bit (klbs),Bit Depth (ft),Surface Torque (ft-lbs)\n"
             "2026-12-01T08:00:00Z,60,18,3000,3000\n2026-12-01T08:00:02Z,80,20,3000.5,3500\n"
             "2026-12-01T08:00:04Z,80,20,3001,3600\n")


def test_a_rig_style_log_reads_with_a_column_map_and_the_rigs_unit_spellings(tmp_path):
    """A rig's export names its columns its own way, units in parentheses: `--map` says which is which (the time
    column "Date Time" is known), and klbs and ft-lbs are the rig's spellings of klbf and ft.lbf. By hand: 18 klbs =
    80.07 kN, 3000 ft = 914.4 m, 3000 ft-lbs = 4067.5 N m."""
    log = tmp_path / "rig.csv"
    log.write_text(RIG_STYLE)
    bag = tmp_path / "imported"
    maps = ["--map", "SRPM=Rotary RPM", "--map", "wob=weight on bit", "--map", "BDEP=Bit Depth", "--map",
            "STOR=Surface Torque"]
    result = drill_sim("import", str(log), "-o", str(bag), *maps)
    assert result.returncode == 0, result.stderr
    rows = read_samples(bag).rows
    np.testing.assert_allclose(rows["surface_speed"] / RPM_TO_RAD_S, [60, 80, 80], rtol=1e-12)
    np.testing.assert_allclose(rows["weight"], [18 * 4448.2216152605, 20 * 4448.2216152605, 20 * 4448.2216152605],
                               rtol=1e-12)
    np.testing.assert_allclose(rows["depth"], [914.4, 914.5524, 914.7048], rtol=1e-12)
    np.testing.assert_allclose(rows["surface_torque"][0], 3000 * 1.3558179483314, rtol=1e-12)
    np.testing.assert_allclose(rows["time"], [0.0, 2.0, 4.0])
    # without the map the names it knows, spelled as the rig spells them ("Bit Depth" is BIT_DEPTH), still count
    unmapped = drill_sim("import", str(log), "-o", str(tmp_path / "unmapped"))
    assert unmapped.returncode == 0 and "/bit/depth, /surface/torque" in unmapped.stdout, unmapped.stderr
    assert "/surface/rpm" not in unmapped.stdout and "/bit/weight" not in unmapped.stdout
    driven = tmp_path / "driven"
    result = drill_sim("simulate", "--drive", str(log), "--map", "SRPM=Rotary RPM", "--map", "WOB=Weight on Bit",
                       "--duration", "4", "-o", str(driven), "--quiet")
    assert result.returncode == 0, result.stderr
    rpm = [s.value for s in read_run(driven).setpoints if s.kind == "rpm"]
    assert max(rpm) == pytest.approx(80.0) and min(rpm) >= 60.0  # the ramp 60 -> 80 over 2 s
    by_topic = tmp_path / "by_topic"  # the channels named by topic, as drill_sim fit names them: the same run
    result = drill_sim("simulate", "--drive", str(log), "--map", "surface/rpm=Rotary RPM", "--map",
                       "surface/wob=Weight on Bit", "--duration", "4", "-o", str(by_topic), "--quiet")
    assert result.returncode == 0, result.stderr
    assert [s.value for s in read_run(by_topic).setpoints] == [s.value for s in read_run(driven).setpoints]


@pytest.mark.parametrize("args,said", [
    (["--map", "XYZ=Rotary RPM"], "--map XYZ=Rotary RPM: XYZ is not a channel drill_sim reads (one of surface/rpm, "),
    (["--map", "bit/speed=Rotary RPM"], "--map bit/speed=Rotary RPM: bit/speed is not a channel drill_sim reads"),
    (["--map", "SRPM=Top Drive RPM"], "rig.csv: --map SRPM=Top Drive RPM: no such column (the header has Date Time, "),
    (["--map", "SRPM"], "--map SRPM: expected CHANNEL=COLUMN"),
])
def test_a_bad_column_map_is_one_line(tmp_path, args, said):
    log = tmp_path / "rig.csv"
    log.write_text(RIG_STYLE)
    result = drill_sim("import", str(log), "-o", str(tmp_path / "bag"), *args)
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and said in result.stderr, result.stderr
