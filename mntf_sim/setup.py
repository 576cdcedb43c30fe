from glob import glob

from setuptools import find_packages, setup

PACKAGE = "mntf_sim"
# Console scripts go to lib/mntf_sim (where ros2 run and launch_ros look); the small wrappers in
# bin/ put the same executables on PATH after sourcing the workspace.
EXECUTABLES = ["simulator", "recorder", "player"]

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        ("bin", [f"bin/{name}" for name in EXECUTABLES]),
        (f"share/{PACKAGE}/worlds", glob("worlds/*")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="mntf maintainers",
    maintainer_email="maintainers@mntf-project.org",
    description="Simulated B1 + PandarXT-16, procedural buildings, MCAP bags.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "simulator = mntf_sim.nodes.simulator_node:main",
            "recorder = mntf_sim.nodes.recorder_node:main",
            "player = mntf_sim.nodes.player_node:main",
        ],
    },
)
