"""ament_python package drill_sim: `colcon build` installs the console scripts into lib/drill_sim."""
from glob import glob

from setuptools import setup

PACKAGE = "drill_sim"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=[PACKAGE, f"{PACKAGE}.model", f"{PACKAGE}.live", f"{PACKAGE}.tools", f"{PACKAGE}.bags", "msg_adapters"],
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/config/scenarios", glob("config/scenarios/*.yaml")),
        (f"share/{PACKAGE}/config/logs", glob("config/logs/*")),
        (f"share/{PACKAGE}/config/foxglove", glob("config/foxglove/*.json")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="drill_sim developers",
    maintainer_email="drill_sim@example.com",
    description="Drilling-dynamics simulator for ROS 2 after SPE 77616 (RGD bit-rock model).",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "drill_sim = drill_sim.entry:drill_sim",
            "drill_sim_node = drill_sim.entry:drill_sim_node",
            "drill_sim_scenario = drill_sim.entry:drill_sim_scenario",
            "drill_sim_play = drill_sim.entry:drill_sim_play",
            "drill_sim_record = drill_sim.entry:drill_sim_record",
            "drill_sim_controller = drill_sim.entry:drill_sim_controller",
            "drill_sim_foxglove = drill_sim.entry:drill_sim_foxglove",
            "drill_sim_opcua = drill_sim.entry:drill_sim_opcua",
            "drill_sim_wits = drill_sim.entry:drill_sim_wits",
            "drill_sim_param = drill_sim.entry:drill_sim_param",
        ],
    },
)
