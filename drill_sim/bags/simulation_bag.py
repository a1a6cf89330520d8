"""The simulator's bag: every output topic, the applied setpoints and the resolved parameters.

``resimulate`` needs nothing else to reproduce a run bit for bit: the parameters
fix dt and the initial state, and each setpoint's log time names the step from
which it applied.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Iterable, Mapping

import numpy as np

from drill_sim.model.parameters import Value
from drill_sim.model.scenario import HOOK_LOAD, RPM, WOB
from drill_sim.model.simulation import AppliedSetpoint
from drill_sim.topics import HOOK_LOAD_SETPOINT, RPM_SETPOINT, SAMPLE_TOPICS, WOB_SETPOINT
from msg_adapters.cdr import float64_cdr, sample_payloads, stamps_ns

from .writer import BagWriter

PARAMETERS_METADATA = "drill_sim.parameters"
SETPOINT_TOPICS = {RPM: RPM_SETPOINT, WOB: WOB_SETPOINT, HOOK_LOAD: HOOK_LOAD_SETPOINT}


def encode_parameters(params: Mapping[str, Value]) -> dict[str, str]:
    """Each value as JSON, which keeps floats exact (repr) and types apart."""
    return {name: json.dumps(value) for name, value in params.items()}


def decode_parameters(data: Mapping[str, str]) -> dict[str, Value]:
    return {name: json.loads(text) for name, text in data.items()}


class SimulationBagWriter:
    """A BagWriter set up with the simulator's topics, in ``namespace``."""

    def __init__(self, path: str | Path, params: Mapping[str, Value], namespace: str = "/") -> None:
        self.bag = BagWriter(path)
        self.sample_channels = [self.bag.add_topic(t.in_namespace(namespace), t.msgtype) for t in SAMPLE_TOPICS]
        self.setpoint_channels = {kind: self.bag.add_topic(t.in_namespace(namespace), t.msgtype)
                                  for kind, t in SETPOINT_TOPICS.items()}
        self.bag.add_metadata(PARAMETERS_METADATA, encode_parameters(params))

    @property
    def path(self) -> Path:
        return self.bag.path

    def write(self, samples: np.ndarray, applied: Iterable[AppliedSetpoint] = ()) -> None:
        """Samples and setpoints in log-time order; a sample stamped t precedes a setpoint applied at t."""
        times = samples["time"]
        done = 0
        for setpoint in applied:
            upto = int(np.searchsorted(times, setpoint.time, side="right"))
            self._write_samples(samples[done:upto])
            done = max(done, upto)
            self.bag.write(self.setpoint_channels[setpoint.kind], int(stamps_ns(setpoint.time)),
                           float64_cdr(setpoint.value))
        self._write_samples(samples[done:])

    def _write_samples(self, samples: np.ndarray) -> None:
        if len(samples):
            self.bag.write_fixed(stamps_ns(samples["time"]), self.sample_channels, sample_payloads(samples))

    def close(self) -> None:
        self.bag.close()

    def __enter__(self) -> "SimulationBagWriter":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
