"""The live node on well_a with the rig's machines on (prints, never asserts).

    .venv/bin/python bench/rig_node.py

The highest real_time_factor the node sustains (bench/node_timing.py's ladder) on well_a with the force hook,
then with the drawworks, the wob autodriller and the pumps at 2000 L/min (nine more topics a sample).
"""
from __future__ import annotations

import rclpy
from node_timing import Probe, sustained

from drill_sim.topics import sample_topics

RIG = ("hoist.model:=drawworks", "hoist.controller:=wob", "pumps.model:=hydraulics", "surface.flow_rate:=2000.0")


def main() -> None:
    rclpy.init()
    probe = Probe("rig_probe", light=True)
    sustained(probe, "well_a.yaml")
    machines = dict(setting.split(":=") for setting in RIG)
    sustained(probe, "well_a.yaml", RIG, topics=len(sample_topics(machines)))
    probe.close()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
