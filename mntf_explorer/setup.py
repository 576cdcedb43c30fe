from glob import glob

from setuptools import find_packages, setup

PACKAGE = "mntf_explorer"
# Console scripts go to lib/mntf_explorer (where ros2 run and launch_ros look); the small wrappers in
# bin/ put the same executables on PATH after sourcing the workspace.
EXECUTABLES = ["explorer"]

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
    description="Frontier exploration and path following.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "explorer = mntf_explorer.nodes.explorer_node:main",
        ],
    },
)
