"""What a newcomer meets at the live executables: every bad input one line and exit 2, --help, integers
for doubles, no traceback for a closed pipe (the offline tools' standard, README)."""
from __future__ import annotations

import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import ROOT, claim_domain, cli_env, config, start, tool, wait_until

PARAMS_HEAD = "/**:\n  ros__parameters:\n"
GOOD = PARAMS_HEAD + "    surface:\n      rpm: 60.0\n"


def node(*args: str, timeout: float = 30) -> subprocess.CompletedProcess:
    return tool("drill_sim_node", *args, timeout=timeout)


def write(tmp_path, name: str, text: str) -> str:
    path = tmp_path / name
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize("content,args,words", [
    (PARAMS_HEAD + "    rock:\n      intrinsic_specfic_energy: 1.0e8\n", (),
     "bad.yaml: rock.intrinsic_specfic_energy: unknown parameter"),
    (PARAMS_HEAD + "    rocks:\n      intrinsic_specific_energy: 1.0e8\n", (), "bad.yaml: rocks.intrinsic_specific_energy: "
                                                                              "unknown parameter"),
    ("/drill_sm:\n  ros__parameters:\n    surface:\n      rpm: 90.0\n", (), "bad.yaml: /drill_sm: names no node here"),
    (PARAMS_HEAD + "    bit: [\n", (), "bad.yaml: line 4 not valid YAML"),
    (PARAMS_HEAD + "    bit:\n      radius: 7.0\n", (), "bad.yaml: bit.radius: 7.0 is out of range: expected a number in [0.01, 1]"),
    (PARAMS_HEAD + "    wellbore:\n      survey_md: [0.0, 900.0, 800.0]\n      survey_inclination: [0, 1, 2]\n"
     "      survey_azimuth: [0, 0, 0]\n    string:\n      model: distributed\n", (),
     "wellbore.survey_md: station 3 (MD 800 m) is not deeper than station 2"),
    (GOOD, ("-p", "enable_at:=30.0"), "-p: enable_at: unknown parameter"),
    (GOOD, ("-p", "surface.rpm:=fast"), "-p: surface.rpm: expected a number in [0, 1000], got 'fast'"),
    (GOOD, ("-p", "top_drive.controller:=z_torque"), "top_drive.controller: z_torque needs the drive with inertia"),
])
def test_a_bad_parameter_stops_the_node_with_one_line(tmp_path, capsys, content, args, words):
    """The node's own entry point, in this process: it checks before ROS starts (one case runs it as a process)."""
    from drill_sim.live.node import main

    assert main(["drill_sim_node", "--ros-args", "--params-file", write(tmp_path, "bad.yaml", content), *args]) == 2
    out, err = capsys.readouterr()
    assert err.count("\n") == 1 and err.startswith("drill_sim_node: ") and words in err, err
    assert out == ""  # nothing started


@pytest.mark.parametrize("args,words", [
    (("--ros-args", "--params-file", "/no/such.yaml"), "/no/such.yaml: no such file"),
    (("--params-file", str(config("default.yaml"))), "unrecognized arguments: --params-file"),
    (("--bogus",), "unrecognized arguments: --bogus"),
    (("--ros-args", "-p", f"record.path:={config('')}"), "already exists"),  # found once ROS runs
    (("--ros-args", "-p", "sim.scenario:=/no/such/scenario.yaml"), "/no/such/scenario.yaml: no such file"),
    (("--ros-args", "-p", f"sim.scenario:={config('default.yaml')}"), "default.yaml: expected a non-empty list"),
])
def test_a_bad_command_line_is_one_line(args, words, tmp_path):
    """With an empty compile cache too: the node says what is wrong before it compiles (a fresh-clone run
    once printed the compile notice before the line about an existing record.path)."""
    result = subprocess.run(["drill_sim_node", *args], capture_output=True, text=True, timeout=60,
                            env=cli_env(NUMBA_CACHE_DIR=str(tmp_path / "cache")))
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and words in result.stderr, result.stderr


def test_node_help_lists_its_ros_parameters_and_starts_nothing():
    result = node("--help", timeout=20)
    assert result.returncode == 0 and result.stderr == ""
    assert "usage: drill_sim_node" in result.stdout
    assert "wellbore.survey_md [m] (): a list of numbers in [0, 20000]" in result.stdout
    assert "top_drive.controller * [-] 'pi': one of pi, stiff, soft_torque, z_torque" in result.stdout


def test_integers_are_doubles_in_the_file_on_the_command_line_and_at_run_time(tmp_path):
    from ros_helpers import Client, NodeProcess
    from rosgraph_msgs.msg import Clock

    params = write(tmp_path, "ints.yaml", PARAMS_HEAD + "    sim:\n      real_time_factor: 5\n    surface:\n      wob: 70000\n")
    process = NodeProcess(tmp_path, "surface.rpm:=70", extra_ros_args=("--params-file", params))
    client = Client("ints")
    clock = client.subscribe("/clock", Clock)
    try:
        client.wait_for(lambda: len(clock) > 20, 90.0, "/clock")  # a fresh clone compiles the kernel first
        assert client.set_parameter("/drill_sim", "surface.rpm", 90).successful
        refused = client.set_parameter("/drill_sim", "surface.rpm", "ninety")
        assert not refused.successful and "surface.rpm" in refused.reason
    finally:
        assert process.stop() == 0, process.output
        client.close()
    assert "simulating at real-time factor 5" in process.output


def test_a_closed_pipe_is_no_traceback(tmp_path):
    bag = tmp_path / "bag"
    simulated = tool("drill_sim", "simulate", "--duration", "2", "-o", str(bag), "--quiet", timeout=120)
    assert simulated.returncode == 0, simulated.stderr
    piped = subprocess.run(f"drill_sim inspect {bag} | head -2", shell=True, capture_output=True, text=True,
                           env=cli_env(), timeout=60)
    assert len(piped.stdout.splitlines()) == 2 and piped.stderr == "", piped.stderr


def test_the_controller_checks_its_own_parameters_and_takes_an_integer_time(tmp_path):
    bad = tool("drill_sim_controller", "--mode", "torque_feedback", "--ros-args", "-p", "enable_at:=30.0", timeout=30)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1
    assert "-p: enable_at: unknown parameter (drill_sim_controller has enabled, rpm_reference" in bad.stderr
    helped = tool("drill_sim_controller", "--help", timeout=30)
    assert helped.returncode == 0 and "enable_at_time: the reference passed through until the torque read-outs reach this" in helped.stdout
    log = tmp_path / "controller.log"
    with log.open("w") as out:
        running = subprocess.Popen(["drill_sim_controller", "--mode", "torque_feedback", "--ros-args", "-p",
                                    "enable_at_time:=30"], stdout=out, stderr=subprocess.STDOUT, env=cli_env())
        wait_until(lambda: "torque_feedback:" in log.read_text() or running.poll() is not None, 30.0,
                   "the controller's first line", 0.1)
        running.send_signal(signal.SIGINT)
        assert running.wait(timeout=20) == 0
    text = log.read_text()
    assert "one setpoint every 1 samples, off" in text and "Traceback" not in text


def test_the_scenario_driver_says_what_it_waits_for_and_gives_up(tmp_path):
    alone = subprocess.run(["drill_sim_scenario", str(config("scenarios/rpm_step.yaml")), "--wait", "1"],
                           capture_output=True, text=True, env=cli_env(ROS_DOMAIN_ID=str(claim_domain())), timeout=60)
    assert alone.returncode == 2 and "Traceback" not in alone.stderr
    assert alone.stderr.splitlines() == [
        "drill_sim_scenario: waiting for /clock from the simulator (at most 1 s)",
        "drill_sim_scenario: no /clock from a simulator within 1 s (is drill_sim_node running, in this ROS_DOMAIN_ID "
        "and namespace?)"]
    waiting = subprocess.Popen(["drill_sim_scenario", str(config("scenarios/rpm_step.yaml"))], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, env=cli_env(ROS_DOMAIN_ID=str(claim_domain())))
    said = waiting.stderr.readline()  # interrupted while it waits: Ctrl-C is a clean exit
    waiting.send_signal(signal.SIGINT)
    out, err = waiting.communicate(timeout=20)
    assert "waiting for /clock" in said and waiting.returncode == 0 and "Traceback" not in err


@pytest.mark.live(alone=False)  # what is sent and the exit: the same on a busy machine (conftest.py)
def test_the_scenario_driver_sends_nothing_to_a_clock_without_a_simulator():
    """A /clock with nothing that takes both setpoints (a player's; here the test's, which takes the rpm only)
    is no simulator: the driver sends nothing, though the clock passes rpm_step's ramp (30-35 s), and gives
    up with one line and exit 2."""
    from builtin_interfaces.msg import Time
    from ros_helpers import Client
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64

    client = Client("clock_only")
    try:
        clock = client.publisher("/clock", Clock)
        heard = client.subscribe("/surface/rpm_setpoint", Float64)
        driver = start("drill_sim_scenario", str(config("scenarios/rpm_step.yaml")), "--wait", "3")
        now = 0.0
        while driver.poll() is None and now < 1e5:
            clock.publish(Clock(clock=Time(sec=int(now))))
            now += 5.0  # the ramp's start and end (30 s, 35 s) among the times sent
            time.sleep(0.05)
        out, err = driver.communicate(timeout=20)
    finally:
        client.close()
    assert driver.returncode == 2, err
    assert err.splitlines() == [
        "drill_sim_scenario: waiting for /clock from the simulator (at most 3 s)",
        "drill_sim_scenario: /clock came, but nothing took /surface/rpm_setpoint and /surface/hook_load_setpoint "
        "within 3 s more (is the clock drill_sim_node's, not a player's?)"]
    assert heard == [] and now > 35.0


@pytest.mark.live(alone=False)  # order, values and exits: the same on a busy machine (conftest.py)
def test_the_examples_run_against_a_live_node_and_stop_cleanly(tmp_path):
    from ros_helpers import NodeProcess

    from drill_sim.bags.simulation_bag import read_run

    bag = tmp_path / "examples"
    node = NodeProcess(tmp_path, "sim.real_time_factor:=5.0", f"record.path:={bag}")
    examples = config("").parent / "examples"
    try:
        driven = tool(sys.executable, str(examples / "read_and_drive.py"), "--at", "3", "--until", "8", timeout=120)
        assert driven.returncode == 0 and "Traceback" not in driven.stderr, driven.stderr
        assert "before" in driven.stdout and "after the setpoint" in driven.stdout
        controller = subprocess.Popen([sys.executable, str(examples / "my_controller.py")], stdout=subprocess.PIPE,
                                      stderr=subprocess.PIPE, text=True, env=cli_env())
        from ros_helpers import Client
        from std_msgs.msg import Float64

        client = Client("watch")
        heard = client.subscribe("/surface/rpm_setpoint", Float64)
        try:
            client.wait_for(lambda: len(heard) > 20, 60.0, "the example controller's setpoints")  # 10 a second
        finally:
            client.close()
        controller.send_signal(signal.SIGINT)
        out, err = controller.communicate(timeout=20)
        assert controller.returncode == 0 and "Traceback" not in err, err
    finally:
        assert node.stop() == 0, node.output
    rpms = [s.value for s in read_run(bag).setpoints if s.kind == "rpm"]
    # the example's step, then the controller's setpoints, one per torque read-out (some after the bag closed)
    assert 120.0 in rpms and len(rpms) > 10


def test_nothing_to_do_is_said_in_one_line_and_exit_2(tmp_path):
    bag = tmp_path / "short"
    assert subprocess.run(["drill_sim", "simulate", "--duration", "2", "-o", str(bag), "--quiet"], env=cli_env(),
                          capture_output=True, timeout=120).returncode == 0
    cases = [
        (["drill_sim_play", str(bag), "--start-offset", "100"], "nothing to play: --start-offset 100 s is past its last"),
        (["drill_sim", "plot", str(bag), "-o", str(tmp_path / "x.png"), "--topics", "string"],
         "nothing to draw for string: the string panels need the string/*_profile topics of a distributed pipe"),
    ]
    for command, words in cases:
        result = subprocess.run(command, capture_output=True, text=True, env=cli_env(), timeout=60)
        assert result.returncode == 2 and words in result.stderr, result.stderr
        assert "Traceback" not in result.stderr and "published 0 messages" not in result.stderr
    assert not (tmp_path / "x.png").exists()


# Every executable as a user starts it, running until stopped ({tmp}: this test's directory; {bag}: a bag).
RUNNING = {
    "drill_sim": ["drill_sim", "simulate", "--duration", "100000", "-o", "{tmp}/simulated", "--quiet"],
    "drill_sim_node": ["drill_sim_node"],
    "drill_sim_scenario": ["drill_sim_scenario", str(config("scenarios/rpm_step.yaml"))],
    "drill_sim_play": ["drill_sim_play", "{bag}", "--loop"],
    "drill_sim_record": ["drill_sim_record", "-o", "{tmp}/recorded", "--all"],
    "drill_sim_controller": ["drill_sim_controller", "--mode", "torque_feedback"],
    "drill_sim_foxglove": ["drill_sim_foxglove", "--port", "0"],
    "drill_sim_opcua": ["drill_sim_opcua", "--port", "48777"],
    "drill_sim_wits": ["drill_sim_wits", "--port", "48778"],
    "drill_sim_param": ["drill_sim_param", "get", "surface.rpm"],
}
# what a Ctrl-C ends each with: 0 (a clean stop), 130 (interrupted), 2 for a recorder that recorded nothing
STOPPED = {0, 130, 2}


def past_pythons_own_start(process: subprocess.Popen) -> bool:
    """Whether the program's own imports have begun, after drill_sim.entry took Ctrl-C over: an extension
    module is mapped (the interpreter's start, its site packages and drill_sim.entry map none), or it ended."""
    try:
        maps = Path(f"/proc/{process.pid}/maps").read_text()
    except (FileNotFoundError, ProcessLookupError):
        return True
    return process.poll() is not None or any(
        line.endswith(".so") and ("/lib-dynload/" in line or "/site-packages/" in line) for line in maps.splitlines())


@pytest.mark.live(alone=False)  # order, values and exits: the same on a busy machine (conftest.py)
@pytest.mark.parametrize("delay", [0.0, 0.3, 1.2, 3.0])
def test_ctrl_c_at_any_moment_of_every_executable_is_no_traceback(tmp_path, delay):
    """All ten started together (in one DDS domain: they see each other, as on a rig) and interrupted
    while importing, while starting ROS, and running: each ends with its status and no traceback. The
    moment counts from when the last of them is past Python's own start (a tenth of a second on an idle
    machine, 0.3 s and more with nine starting on two busy cores): a Ctrl-C before drill_sim.entry is
    imported is the interpreter's, and a fixed delay from the start was a bet (CI lost it at 0.3 s)."""
    bag = tmp_path / "bag"
    assert tool("drill_sim", "simulate", "--duration", "2", "-o", str(bag), "--quiet").returncode == 0
    env = cli_env(ROS_DOMAIN_ID=str(claim_domain()))
    started = {name: subprocess.Popen([a.format(tmp=tmp_path, bag=bag) for a in command], stdout=subprocess.PIPE,
                                      stderr=subprocess.PIPE, text=True, env=env)
               for name, command in RUNNING.items()}
    wait_until(lambda: all(past_pythons_own_start(p) for p in started.values()), 60.0,
               "the ten to be past Python's own start", interval=0.002)
    time.sleep(delay)  # the moment of the Ctrl-C, not a wait for anything
    for process in started.values():
        process.send_signal(signal.SIGINT)
    for name, process in started.items():
        out, err = process.communicate(timeout=120)  # ten at once in SCHED_IDLE on a loaded machine: one took > 30 s
        assert process.returncode in STOPPED, (name, process.returncode, err[-500:])
        assert "Traceback" not in err and "KeyboardInterrupt" not in err, (name, err[-800:])


@pytest.mark.parametrize("command", [
    "drill_sim --help", "drill_sim info", "drill_sim inspect {bag}", "drill_sim summary {bag}",
    "drill_sim_node --help", "drill_sim_scenario --help", "drill_sim_play --help", "drill_sim_record --help",
    "drill_sim_controller --help", "drill_sim_foxglove --help", "drill_sim_opcua --help", "drill_sim_wits --help",
    "drill_sim_param --help",
    "drill_sim info --params {config}/well_a.yaml",
])
def test_a_closed_pipe_is_silence_from_every_executable(tmp_path, command):
    """``| head -1``: the reader goes away after one line, and the program (unbuffered, PYTHONUNBUFFERED=1,
    so each line is its own write) meets the closed pipe with the lines after it: silence, no traceback."""
    bag = tmp_path / "bag"
    if "{bag}" in command:
        assert tool("drill_sim", "simulate", "--duration", "30", "-o", str(bag), "--quiet").returncode == 0
    line = command.format(bag=bag, config=config("")) + " | head -1"
    piped = subprocess.run(line, shell=True, capture_output=True, text=True, env=cli_env(), timeout=60)
    assert len(piped.stdout.splitlines()) == 1 and piped.stderr == "", (command, piped.stderr[-500:])


WARM_START = """
import drill_sim
from drill_sim.config import load_params
from drill_sim.model import kernel
from drill_sim.model.simulation import Simulation
print("cached before:", kernel.compiled(kernel.run_samples))
rows = Simulation(load_params(None, [])).run(50)
print(drill_sim.__file__, repr(float(rows["torque"][-1])))
"""


def read_only(package: Path) -> tuple[str, ...]:
    """A command prefix that runs what follows it with ``package`` on a read-only bind mount (in a mount namespace
    of its own), as after a colcon install into a system prefix; it execs, so its pid is the program's."""
    return "unshare", "--mount", "sh", "-c", 'mount --bind -o ro "$0" "$0" && exec "$@"', str(package)


@pytest.mark.live
@pytest.mark.own_compile_cache
def test_after_a_cold_compile_the_first_second_is_paced_like_the_rest(tmp_path):
    """The node, started from a read-only copy of the package with an empty user cache, compiles its kernel into
    the user's cache (numba's fallback when the sources' folder cannot be written) before it starts its real-time
    clock: at factor 1 the first second of simulated time reaches a client at the pace of the seconds after it (a
    ratio of the two paces, measured in the same run), not as a burst (it once came in 46 ms). A second start
    from the read-only copy loads the kernel from that cache and computes the same numbers as this tree."""
    from ros_helpers import Client, NodeProcess
    from rosgraph_msgs.msg import Clock

    package, home = tmp_path / "pkg", tmp_path / "home"
    for name in ("drill_sim", "msg_adapters"):
        shutil.copytree(ROOT / name, package / name, ignore=shutil.ignore_patterns("__pycache__"))
    # an empty NUMBA_CACHE_DIR is numba's "not set": the cache goes where numba chooses
    env = {"PYTHONPATH": str(package), "HOME": str(home), "XDG_CACHE_HOME": str(home / ".cache"),
           "NUMBA_CACHE_DIR": "", "NUMBA_DEBUG_CACHE": "1"}
    client = Client("pacing")
    clock = client.subscribe_received("/clock", Clock)
    node = NodeProcess(tmp_path, "sim.real_time_factor:=1.0", env=env, prefix=read_only(package))
    try:
        client.wait_for_sim_time(clock, 3.0, 180.0)
    finally:
        assert node.stop() == 0, node.output
        client.close()
    assert "compiling the model kernel" in node.output and "data saved to" in node.output  # it did start cold
    # in the user cache: the node ran the read-only copy (this tree's sources' folder can be written)
    assert list((home / ".cache" / "numba").rglob("kernel.run_samples-*.nbi")), "no kernel in the user cache"
    assert not list(package.rglob("*.nbi"))
    received = np.array([at for at, _ in clock])
    stamps = np.array([m.clock.sec + m.clock.nanosec * 1e-9 for _, m in clock])
    assert stamps[0] <= 0.05  # the client heard the run from its first samples
    first, rest = stamps <= 1.0, (stamps > 1.0) & (stamps <= 3.0)
    pace_first = np.ptp(stamps[first]) / np.ptp(received[first])  # simulated s per wall s
    pace_rest = np.ptp(stamps[rest]) / np.ptp(received[rest])
    assert pace_first / pace_rest == pytest.approx(1.0, abs=0.2), (pace_first, pace_rest)

    warm = subprocess.run([*read_only(package), sys.executable, "-c", WARM_START], capture_output=True, text=True,
                          env=cli_env(**env), timeout=300, cwd=tmp_path)
    assert warm.returncode == 0, warm.stderr
    assert "cached before: True" in warm.stdout and "data loaded from" in warm.stdout
    assert "data saved to" not in warm.stdout
    ran, torque = warm.stdout.splitlines()[-1].split()
    assert ran.startswith(str(package / "drill_sim"))  # the read-only copy ran
    from drill_sim.config import load_params
    from drill_sim.model.simulation import Simulation
    assert float(torque) == float(Simulation(load_params(None, [])).run(50)["torque"][-1])


SWALLOWING = {
    # a library's bare except around an import of its own
    "bare_except": "try:\n    os.kill(os.getpid(), signal.SIGINT)\n    time.sleep(5)\nexcept:\n    pass\n",
    # a callback whose exceptions Python ignores, printing "Exception ignored in" with a traceback (importlib's
    # module-lock weakref callback, a fresh-clone run of drill_sim_record interrupted at 0.6 s)
    "weakref_callback": "class A:\n    pass\na = A()\nr = weakref.ref(a, lambda _: os.kill(os.getpid(), signal.SIGINT))\n"
                        "del a\ntime.sleep(0.1)\n",
}


@pytest.mark.parametrize("where", sorted(SWALLOWING))
def test_a_ctrl_c_that_a_library_swallows_while_importing_still_ends_the_program(tmp_path, where):
    """What entry's handler raises can be swallowed where it lands: by a bare except (fresh-clone runs:
    drill_sim_record and drill_sim_controller interrupted at 0.3-0.55 s went on spinning), or by a callback
    whose exceptions Python reports as ignored. Here the program's module interrupts itself in such a place;
    its main must not run, and nothing is printed."""
    (tmp_path / "swallowing.py").write_text(
        "import os, signal, time, weakref\n" + SWALLOWING[where] +
        "def main():\n"
        "    print('main ran')\n"
        "    return 0\n")
    script = "import sys; from drill_sim.entry import _program; sys.exit(_program('swallowing')())"
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60,
                            env=cli_env(PYTHONPATH=f"{tmp_path}{os.pathsep}{ROOT}"))
    assert result.returncode == 130 and "main ran" not in result.stdout, (result.stdout, result.stderr)
    assert result.stderr == ""


def test_a_ctrl_c_during_the_first_compile_ends_simulate_without_finishing_the_compile(tmp_path):
    """An empty compile cache: simulate says it compiles, and a Ctrl-C then ends it with 130 before the
    compiled kernel is saved (a fresh-clone run once waited for a compile in a worker thread, more than 30 s
    under load). Order, not time: had it waited for the compile, the cache would hold the kernel."""
    cache = tmp_path / "cache"
    process = subprocess.Popen(["drill_sim", "simulate", "--duration", "1000", "-o", str(tmp_path / "bag")],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               env=cli_env(NUMBA_CACHE_DIR=str(cache)))
    assert "compiling the model kernel" in process.stderr.readline()
    time.sleep(1.0)  # the moment of the Ctrl-C: within the compile (about 30 s), not a wait for anything
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=120)
    assert process.returncode == 130 and "Traceback" not in err, err[-800:]
    assert not list(cache.rglob("kernel.run_samples-*.nbi"))  # what the first block compiles


@pytest.mark.parametrize("command", [
    ["drill_sim", "inspect", "no\nsuch"], ["drill_sim", "info", "--params", "no\nsuch.yaml"],
    ["drill_sim_play", "no\nsuch"], ["drill_sim_scenario", "no\nsuch.yaml"],
    ["drill_sim_controller", "--mode", "torque_feedback", "--params", "no\nsuch.yaml"],
    ["drill_sim_node", "--ros-args", "--params-file", "no\nsuch.yaml"],
])
def test_a_file_name_with_a_newline_is_still_one_line(command):
    """Found by bench/fuzz.py (seed 4089816546): the name was printed as it was, over two lines."""
    result = tool(*command, timeout=60)
    assert result.returncode == 2 and result.stderr.count("\n") == 1 and "no\\nsuch" in result.stderr, result.stderr


def test_a_set_typo_is_blamed_on_set_and_the_ros_habit_of_colon_equals_is_taken(tmp_path):
    typo = tool("drill_sim", "info", "--params", str(config("default.yaml")), "--set", "surface.rmp=120")
    assert typo.returncode == 2 and typo.stderr.strip() == "drill_sim info: --set: surface.rmp: unknown parameter"
    clash = tool("drill_sim", "info", "--params", str(config("default.yaml")), "--set", "hoist.controller=wob")
    assert clash.returncode == 2 and clash.stderr.startswith("drill_sim info: --set: hoist.controller:")
    ros = tool("drill_sim", "info", "--params", str(config("default.yaml")), "--set", "surface.rpm:=120")
    assert ros.returncode == 0 and "steady state at 120 rpm" in ros.stdout, ros.stderr


def test_export_and_plot_make_the_folder_they_write_into(tmp_path):
    bag = tmp_path / "bag"
    assert tool("drill_sim", "simulate", "--params", str(config("default.yaml")), "--duration", "2", "-o", str(bag),
                "--quiet").returncode == 0
    for command, target in (("export", tmp_path / "new" / "run.csv"), ("plot", tmp_path / "other" / "deeper" / "p.png")):
        result = tool("drill_sim", command, str(bag), "-o", str(target))
        assert result.returncode == 0 and target.stat().st_size > 1000, result.stderr


def test_a_summary_never_prints_a_negative_zero():
    from drill_sim.model import kernel
    from drill_sim.report import summary_line

    rows = np.zeros(100, dtype=[(name, "f8") for name in kernel.SAMPLE_FIELDS])
    rows["rate_of_penetration"] = -1e-6  # a bit creeping up by 3.6 mm/h
    line = summary_line("run", rows, 0.108)
    assert "ROP 0.0 m/h" in line and "-0.0" not in line


def test_a_run_driven_by_a_rig_log_ends_with_one_summary_not_one_per_row(tmp_path):
    """config/logs/connection_restart.csv has 61 rows, each a setpoint change: the run's summary is the whole
    run (and the closing line), not a phase per row (2835 lines for a 30-s log at 100 Hz once)."""
    result = tool("drill_sim", "simulate", "--params", str(config("default.yaml")), "--drive",
                  str(config("logs/connection_restart.csv")), "--duration", "30", "-o", str(tmp_path / "bag"), "--quiet")
    assert result.returncode == 0, result.stderr
    lines = result.stdout.strip().splitlines()
    assert len(lines) == 3 and lines[0].startswith("t = 10..30 s:")  # the last 20 s, as a run without a scenario
    assert lines[1].startswith("whole run:") and lines[2].startswith("simulated 30 s")


def test_a_survey_with_the_log_importers_units_in_feet_and_its_own_blame(tmp_path):
    """A survey as the log importer writes headers, 'MD [ft],INC [deg],AZI [deg]': 3280.84 ft is 1000 m. With the
    lumped string the deviated well is refused in the survey's name, not the params file's; an unknown unit is one
    line naming the column."""
    survey = tmp_path / "survey.csv"
    survey.write_text("MD [ft],INC [deg],AZI [deg]\n0,0,0\n3280.84,0,0\n6561.68,30,45\n")
    result = tool("drill_sim", "info", "--params", str(config("default_distributed.yaml")), "--survey", str(survey))
    assert result.returncode == 0, result.stderr
    # 1000 m vertical, then 1000 m building to 30 deg: the bit at 1200 m MD is 200 m into the build
    assert "wellbore: 3 survey stations, bit at MD 1200 m, largest dogleg severity 0.9 deg/30 m" in result.stdout.replace(
        " TVD 1199.63 m,", "")
    lumped = tool("drill_sim", "info", "--params", str(config("default.yaml")), "--survey", str(survey))
    assert lumped.returncode == 2 and lumped.stderr.startswith(f"drill_sim info: {survey}: wellbore.survey_inclination")
    survey.write_text("MD (yd),INC,AZI\n0,0,0\n")
    odd = tool("drill_sim", "info", "--params", str(config("default_distributed.yaml")), "--survey", str(survey))
    assert odd.returncode == 2 and "column MD: unit 'yd' not known" in odd.stderr and odd.stderr.count("\n") == 1


@pytest.mark.live(alone=False)  # order, values and exits: the same on a busy machine (conftest.py)
def test_drill_sim_param_gets_and_sets_the_running_nodes_parameters_and_says_a_refusal_in_one_line(tmp_path):
    """What the README gives for `ros2 param set` (the .venv has no ros2 command line): set, then get, through the
    node's parameter services, an integer taken for a double; a refusal is one line naming the parameter, exit 2."""
    from ros_helpers import NodeProcess

    env = cli_env(ROS_DOMAIN_ID=str(claim_domain()))
    node = NodeProcess(tmp_path, env={"ROS_DOMAIN_ID": env["ROS_DOMAIN_ID"]})

    def param(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(["drill_sim_param", *args, "--wait", "60"], capture_output=True, text=True, env=env,
                              timeout=120)

    try:
        assert param("set", "rock.intrinsic_specific_energy", "120e6").stdout == \
            "rock.intrinsic_specific_energy: set to 120000000.0\n"
        got = param("get", "rock.intrinsic_specific_energy", "surface.rpm")
        assert got.stdout.splitlines() == ["rock.intrinsic_specific_energy: 120000000.0", "surface.rpm: 60.0"], \
            got.stderr
        assert param("set", "rock.contact_stress", "60").stdout == "rock.contact_stress: set to 60.0\n"  # int -> double
        refusals = []
        for args, said in [
            (("set", "rock.intrinsic_specific_energy", "-5"), "drill_sim_param: rock.intrinsic_specific_energy: "
                                                               "-5.0 is out of range: expected a number in [1e+06, "),
            (("set", "rock.intrinsic_specific_energy", "nan"), "rock.intrinsic_specific_energy: nan is out of range"),
            (("set", "bit.radius", "0.1"), "drill_sim_param: bit.radius: fixed while the node runs"),
            (("set", "top_drive.controller", "z_torque"), "drill_sim_param: top_drive.controller: z_torque needs the "
                                                          "drive with inertia"),  # the node's own check
            (("set", "rock.intrinsic_specific_energy", "hard"), "rock.intrinsic_specific_energy: 'hard' is not a "
                                                                 "number"),
            (("get", "rok.contact_stress"), "rok.contact_stress: not a parameter of drill_sim (did you mean "
                                            "rock.contact_stress"),
        ]:  # all at once, each its own process
            refused = start("drill_sim_param", *args, "--wait", "60", env={**env, "PYTHONFAULTHANDLER": "1"})
            refusals.append((args, said, refused))
        for args, said, refused in refusals:
            try:
                _, err = refused.communicate(timeout=120)
            except subprocess.TimeoutExpired:  # one hung once after its line (a fresh clone): its threads' stacks
                refused.send_signal(signal.SIGABRT)  # faulthandler's dump of every thread
                raise AssertionError((args, "hung after its line", refused.communicate(timeout=30)[1])) from None
            assert refused.returncode == 2 and err.count("\n") == 1 and said in err, (args, err)
        assert param("get", "rock.intrinsic_specific_energy").stdout == "rock.intrinsic_specific_energy: 120000000.0\n"
    finally:
        assert node.stop() == 0, node.output
    alone = subprocess.run(["drill_sim_param", "get", "surface.rpm", "--wait", "1"], capture_output=True, text=True,
                           env=env, timeout=60)
    assert alone.returncode == 2 and "no node drill_sim answered within 1 s" in alone.stderr


def test_one_params_file_for_the_whole_rig_each_executable_takes_its_own_keys_and_leaves_the_others(tmp_path):
    """A '/**:' file is shared by every node of a launch: the simulator's keys and the controller's side by side.
    Each executable takes its own (the controller's enable_at_time: 30 leaves it off), leaves the other's alone,
    and still refuses a misspelling of a key, and the other's keys in a section naming it."""
    import yaml

    tree = yaml.safe_load(config("default.yaml").read_text())
    tree["/**"]["ros__parameters"].update({"rate": 10.0, "enable_at_time": 30})
    rig = tmp_path / "rig.yaml"
    rig.write_text(yaml.safe_dump(tree))
    env = cli_env(ROS_DOMAIN_ID=str(claim_domain()))
    for command, started in ((["drill_sim_controller", "--mode", "torque_feedback"], "one setpoint every 1 samples, off"),
                             (["drill_sim_node"], "simulating at real-time factor")):
        log = tmp_path / f"{command[0]}.log"
        with log.open("w") as out:
            running = subprocess.Popen([*command, "--ros-args", "--params-file", str(rig)], stdout=out,
                                       stderr=subprocess.STDOUT, env=env)
            deadline = time.monotonic() + 90
            while started not in log.read_text() and time.monotonic() < deadline and running.poll() is None:
                time.sleep(0.1)
            running.send_signal(signal.SIGINT)
            assert running.wait(timeout=30) == 0, log.read_text()
        assert started in log.read_text() and "Traceback" not in log.read_text(), log.read_text()
    misspelled = tmp_path / "misspelled.yaml"
    misspelled.write_text("/**:\n  ros__parameters:\n    rat: 10.0\n")
    named = tmp_path / "named.yaml"
    named.write_text("drill_sim_controller:\n  ros__parameters:\n    bit:\n      radius: 0.108\n")
    for command, path, said in (
            (["drill_sim_controller", "--mode", "torque_feedback"], misspelled, f"{misspelled}: rat: unknown parameter"),
            (["drill_sim_node"], misspelled, f"{misspelled}: rat: unknown parameter"),
            (["drill_sim_controller", "--mode", "torque_feedback"], named, f"{named}: bit.radius: unknown parameter")):
        refused = subprocess.run([*command, "--ros-args", "--params-file", str(path)], capture_output=True, text=True,
                                 env=env, timeout=60)
        assert refused.returncode == 2 and refused.stderr.count("\n") == 1 and said in refused.stderr, refused.stderr


def test_a_survey_that_stops_above_the_bit_is_projected_to_it_and_said(tmp_path):
    """The last survey station is often some way above the bit (the MWD sensor's offset); the path is projected to
    the bit along the last station's inclination and azimuth, and the tools say so (once, on stderr; exit 0). By
    hand: from the last station at 2000 m MD (30 deg) to the bit at 2500 m, 500 m along 30 deg add 500 cos 30 deg =
    433.0 m of TVD. well_a's own survey reaches its bit: nothing said."""
    from drill_sim.config import load_params
    from drill_sim.model.wellbore import well_path_from

    survey = tmp_path / "short.csv"
    survey.write_text("MD [m],INC [deg],AZI [deg]\n0,0,0\n500,0,0\n2000,30,40\n")
    said = tool("drill_sim", "info", "--params", str(config("well_a.yaml")), "--survey", str(survey))
    assert said.returncode == 0, said.stderr
    assert said.stderr == ("drill_sim info: the survey ends at MD 2000 m, 500 m above the bit (MD 2500 m, "
                           "string.pipe_length + string.bha_length): the path is projected to the bit along its last "
                           "station's inclination and azimuth\n"), said.stderr
    params = load_params(config("well_a.yaml"), survey=survey)
    tvd = well_path_from(params).terms(np.array([2000.0, 2500.0])).tvd
    assert tvd[1] - tvd[0] == pytest.approx(500 * math.cos(math.radians(30)), rel=1e-12)
    assert tool("drill_sim", "info", "--params", str(config("well_a.yaml"))).stderr == ""


def test_an_export_says_which_recorded_channel_it_leaves_out_for_want_of_a_finite_value(tmp_path):
    """A run hanging off bottom makes no hole: its MSE is infinite throughout, and the export leaves the column
    out, saying so in one line; a run that drills keeps it and says nothing."""
    hanging, drilling = tmp_path / "hanging", tmp_path / "drilling"
    assert tool("drill_sim", "simulate", "--set", "sim.initial_state=off_bottom", "--duration", "3", "-o",
                str(hanging), "--quiet").returncode == 0
    assert tool("drill_sim", "simulate", "--duration", "3", "-o", str(drilling), "--quiet").returncode == 0
    said = tool("drill_sim", "export", str(hanging), "-o", str(tmp_path / "hanging.las"))
    assert said.returncode == 0 and said.stderr == (f"{hanging}: no finite value of MSE (infinite throughout: the "
                                                    "bit made no hole); left out\n"), said.stderr
    assert "MSE" not in said.stdout and "SSS" in said.stdout
    kept = tool("drill_sim", "export", str(drilling), "-o", str(tmp_path / "drilling.las"))
    assert kept.returncode == 0 and kept.stderr == "" and ", MSE" in kept.stdout
