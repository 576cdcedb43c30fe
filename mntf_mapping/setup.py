from glob import glob

from setuptools import find_packages, setup

PACKAGE = "mntf_mapping"
# Console scripts go to lib/mntf_mapping (where ros2 run and launch_ros look); the small wrappers in
# bin/ put the same executables on PATH after sourcing the workspace.
EXECUTABLES = ["map_publisher", "occupancy_mapper", "room_segmenter"]

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        ("bin", [f"bin/{name}" for name in EXECUTABLES]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="mntf maintainers",
    maintainer_email="maintainers@mntf-project.org",
    description="Occupancy mapping, room segmentation, navigation graph, static map publisher.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "map_publisher = mntf_mapping.nodes.map_publisher_node:main",
            "occupancy_mapper = mntf_mapping.nodes.occupancy_mapper_node:main",
            "room_segmenter = mntf_mapping.nodes.room_segmenter_node:main",
        ],
    },
)
