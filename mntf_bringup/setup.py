from glob import glob

from setuptools import find_packages, setup

PACKAGE = "mntf_bringup"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml") + glob("config/*.rviz")),
        (f"share/{PACKAGE}/launch", glob("launch/*.py")),
        (f"share/{PACKAGE}/rviz", glob("rviz/*.rviz")),
        ("bin", ["bin/mntf", "bin/plan_route"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="mntf maintainers",
    maintainer_email="maintainers@mntf-project.org",
    description="The mntf command, the process launcher, stack configuration and launch files.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "mntf = mntf_bringup.cli:main",
            "plan_route = mntf_bringup.examples.plan_route:main",
        ],
    },
)
