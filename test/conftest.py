import fcntl
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from helpers import claim_domain  # noqa: E402  (importable once the line above ran)

# Every test run gets a DDS domain no concurrent run holds, and discovery on loopback only, so it never
# sees another run or another machine.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ["ROS_DOMAIN_ID"] = str(claim_domain())

ALONE_GROUP = "live_alone"


def pytest_configure(config) -> None:
    config.addinivalue_line("markers", "live(alone=True): runs real-time ROS processes; alone on the machine unless "
                            "alone=False: what it claims holds whatever CPU it gets (below)")
    config.addinivalue_line("markers", "own_compile_cache: compiles the kernel into a cache of its own; starts first, "
                            "without waiting for the suite's warm-up")
    if not hasattr(config, "workerinput"):  # the run itself, before it starts its workers
        _warm_up_the_compile_cache()


_WARM_UP: list[subprocess.Popen] = []


def _warm_up_the_compile_cache() -> None:
    """One process compiles the kernel into the package's cache (test/warm_cache.py) while the workers start;
    it holds a lock until it ends, which a test takes shared before its first use of the kernel (below). Two
    processes compiling at once would each take half a minute of a core, and a test's node would wait for it."""
    with open(_run_file("warm"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        _WARM_UP.append(subprocess.Popen([sys.executable, str(Path(__file__).with_name("warm_cache.py"))],
                                         pass_fds=(lock.fileno(),), stdout=subprocess.DEVNULL))


_WARMED: list[bool] = []


def _wait_for_the_warm_up(item: pytest.Item) -> None:
    """Once per worker, before its first test that uses the package's cache: the warm-up is over for good."""
    if not _WARMED and item.get_closest_marker("own_compile_cache") is None:
        with open(_run_file("warm"), "a") as lock:
            fcntl.flock(lock, fcntl.LOCK_SH)
        _WARMED.append(True)


def _alone(item: pytest.Item) -> bool:
    live = item.get_closest_marker("live")
    return live is not None and live.kwargs.get("alone", True)


def pytest_collection_modifyitems(config, items: list[pytest.Item]) -> None:
    """The tests that must have the machine to themselves come first, as one group (``--dist loadgroup``
    sends it to one worker, which runs them one after the other); every other test is grouped by its file, so
    that a module's fixtures are made once, as with ``--dist loadfile``."""
    items.sort(key=lambda item: (not _alone(item), item.get_closest_marker("own_compile_cache") is None))
    for item in items:
        item.add_marker(pytest.mark.xdist_group(ALONE_GROUP if _alone(item) else item.nodeid.split("::")[0]))


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    """``make test`` runs three pytest workers on two cores. A test marked ``live`` (real-time nodes, players,
    recorders, controllers: pacing, losses and stalls depend on the CPU they get) must not share the CPU.

    Where the run may lower and raise its processes' scheduling class (CAP_SYS_NICE, as root in CI), every
    other test runs in the class SCHED_IDLE: it gets only the CPU time that nothing else wants, and a process
    of the live test that wakes up takes its core at once. So offline tests go on beside a live one without
    taking CPU from it, on the two workers that do not run the live group, and a live test takes a lock
    exclusively only against another live test.

    Without that right, a live test takes the lock exclusively that every other test takes shared: it starts
    once the other workers' tests have ended, and they wait until it has ended (setup, module fixtures and
    teardown included).

    A ``live(alone=False)`` test claims only what holds whatever CPU it gets: order, counts, values, exit
    statuses and lines, or a loop in lockstep (the node steps on only once the controller has answered each
    sample, every answer counted); only its duration depends on the CPU, so it counts as an offline test.
    Without workers the lock is never contended."""
    _wait_for_the_warm_up(item)
    alone = _alone(item)
    if _may_yield_the_cpu():
        _schedule_process_tree(os.SCHED_OTHER if alone else os.SCHED_IDLE)
        if not alone:
            yield
            return
    with open(_run_file("share"), "w") as share:
        fcntl.flock(share, fcntl.LOCK_EX if alone else fcntl.LOCK_SH)
        yield


_MAY_YIELD: list[bool] = []


def _may_yield_the_cpu() -> bool:
    """Whether this run's processes may go to SCHED_IDLE and back: tried once, in a child process."""
    if not _MAY_YIELD:
        probe = ("import os; p = os.sched_param(0); os.sched_setscheduler(0, os.SCHED_IDLE, p); "
                 "os.sched_setscheduler(0, os.SCHED_OTHER, p)")
        _MAY_YIELD.append("PYTEST_XDIST_WORKER" in os.environ
                          and subprocess.run([sys.executable, "-c", probe], capture_output=True).returncode == 0)
    return _MAY_YIELD[0]


_POLICY: list[int] = []  # the scheduling class this worker's tree is in


def _schedule_process_tree(policy: int) -> None:
    """Put every thread of this worker and of the processes it started (a module fixture's node, say) in the
    scheduling class ``policy``; threads and processes started later inherit it from the thread that starts
    them, so the tree is walked only when the class changes."""
    if _POLICY == [policy]:
        return
    _POLICY[:] = [policy]
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            parent = int(stat.read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            continue
        children.setdefault(parent, []).append(int(stat.parent.name))
    pending = [os.getpid()]
    while pending:
        pid = pending.pop()
        pending.extend(children.get(pid, ()))
        for task in Path(f"/proc/{pid}/task").glob("[0-9]*"):
            try:
                os.sched_setscheduler(int(task.name), policy, os.sched_param(0))
            except OSError:  # the thread or process has just ended
                pass


def _run_file(name: str) -> Path:
    """A lock the workers of this run share, named after the run's own process (the workers' parent), so that
    a concurrent run is not held up."""
    run = os.getppid() if "PYTEST_XDIST_WORKER" in os.environ else os.getpid()
    return Path(tempfile.gettempdir()) / f"drill_sim_test_{name}_{run}.lock"


def pytest_unconfigure(config) -> None:
    if not hasattr(config, "workerinput"):  # the run itself, not one of its workers: the locks are done with
        for warm_up in _WARM_UP:
            warm_up.wait()
        for name in ("share", "warm"):
            _run_file(name).unlink(missing_ok=True)
