"""The executables' entry points (setup.py's console_scripts).

Each imports its program with a Ctrl-C handler that ends it quietly with status 130: the imports take a
second or so at start, and a Ctrl-C then would otherwise print a KeyboardInterrupt traceback (or, where the
handler's exception lands in a callback Python ignores exceptions of, an "Exception ignored" report). Once
imported, the program's own handling of Ctrl-C applies (a clean stop, the bag closed); a Ctrl-C before it
takes over ends it quietly with 130 too. A reader that goes away (``| head``) ends any of them silently
with status 0.
"""
from __future__ import annotations

import importlib
import os
import signal
import sys
from collections.abc import Callable
from types import FrameType


_INTERRUPTED: list[bool] = []  # a Ctrl-C came while importing


def _interrupted(signum: int, frame: FrameType | None) -> None:
    _INTERRUPTED.append(True)
    raise SystemExit(130)


def _quiet_when_interrupted(unraisable: sys.UnraisableHookArgs) -> None:
    """sys.unraisablehook while importing: what ``_interrupted`` raised inside a callback whose exceptions
    Python ignores (importlib's module-lock weakref callback) is not reported; the import goes on and the
    program ends with 130 after it. Anything else is reported as usual."""
    if not (_INTERRUPTED and isinstance(unraisable.exc_value, SystemExit)):
        sys.__unraisablehook__(unraisable)


def _interrupt_again(unraisable: sys.UnraisableHookArgs) -> None:
    """sys.unraisablehook while the program runs: a Ctrl-C that landed in a C callback whose exceptions Python
    ignores (numba's JIT notifying its object cache while it loads the kernel) would be lost, and the program
    would go on as if none came; it is raised again, to be taken where Python can (the program's own handler).
    Anything else is reported as usual."""
    if isinstance(unraisable.exc_value, KeyboardInterrupt):
        signal.raise_signal(signal.SIGINT)
        return
    sys.__unraisablehook__(unraisable)


def reader_gone() -> int:
    """After a BrokenPipeError on stdout: nothing more to say, and no second error when Python flushes
    stdout at exit. The status of a program whose reader stopped reading: 0."""
    os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0


def _program(module: str) -> Callable[[], int]:
    def start() -> int:
        previous, previous_hook = signal.signal(signal.SIGINT, _interrupted), sys.unraisablehook
        sys.unraisablehook = _quiet_when_interrupted
        try:
            main = importlib.import_module(module).main
        except Exception:
            if _INTERRUPTED:  # a library that turns what interrupted its import into an ImportError (rclpy)
                return 130
            raise
        finally:
            signal.signal(signal.SIGINT, previous)
            sys.unraisablehook = previous_hook
        if _INTERRUPTED:  # a library that caught what interrupted its import (a bare except) and carried on
            return 130
        sys.unraisablehook = _interrupt_again
        try:
            return main()
        except KeyboardInterrupt:  # before the program took Ctrl-C over (its argument parsing, rclpy.init)
            return 130
        except BrokenPipeError:
            return reader_gone()
    start.__doc__ = f"{module}.main, imported quietly interruptible"
    return start


drill_sim = _program("drill_sim.tools.cli")
drill_sim_node = _program("drill_sim.live.node")
drill_sim_scenario = _program("drill_sim.live.scenario_driver")
drill_sim_play = _program("drill_sim.live.player")
drill_sim_record = _program("drill_sim.live.recorder")
drill_sim_controller = _program("drill_sim.live.controller")
drill_sim_foxglove = _program("drill_sim.live.live_view")
drill_sim_opcua = _program("drill_sim.live.opcua_bridge")
drill_sim_wits = _program("drill_sim.live.wits")
drill_sim_param = _program("drill_sim.live.param")
