"""Every import of a package is a dependency in its package.xml, and the robot image provides it.

No container engine runs on the development machines, so this static check stands in for
``docker build``: it reads each package's Python imports (the package, its launch files), maps
them to rosdep keys, and fails when a key is missing from the package.xml or when
``docker/Dockerfile`` neither installs it (apt or pip, at the version pinned in
``requirements.in``) nor copies the package.
"""

from __future__ import annotations

import ast
import re
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = sorted(p.parent for p in ROOT.glob("mntf_*/package.xml"))
DOCKERFILE = (ROOT / "docker" / "Dockerfile").read_text()

# Python module -> (rosdep key, what the Dockerfile installs for it: "apt:<name>" or
# "pip:<name>"). Keys ending in -pip follow rosdep's convention for PyPI-only packages; torch
# comes from pip because Debian's is too old and the B1's Jetson needs NVIDIA's wheel.
THIRD_PARTY = {
    "numpy": ("python3-numpy", "apt:python3-numpy"),
    "scipy": ("python3-scipy", "apt:python3-scipy"),
    "cv2": ("python3-opencv", "apt:python3-opencv"),
    "yaml": ("python3-yaml", "apt:python3-yaml"),
    "sklearn": ("python3-sklearn", "apt:python3-sklearn"),
    "matplotlib": ("python3-matplotlib", "apt:python3-matplotlib"),
    "torch": ("python3-torch", "pip:torch"),
    "tqdm": ("python3-tqdm", "pip:tqdm"),
    "skfmm": ("python3-scikit-fmm-pip", "pip:scikit-fmm"),
    "rosbags": ("python3-rosbags-pip", "pip:rosbags"),
    "mcap": ("python3-mcap-pip", "pip:mcap"),
    "safetensors": ("python3-safetensors-pip", "pip:safetensors"),
    "ompl": ("python3-ompl-pip", "pip:ompl"),
}
# ROS packages in the ros:jazzy-ros-base image the Dockerfile starts from (REP 2001: ros_core
# holds rclpy, launch, the common_interfaces and rcl_interfaces; ros_base adds geometry2).
ROS_BASE = {
    "ament_index_python",
    "builtin_interfaces",
    "diagnostic_msgs",
    "geometry_msgs",
    "launch",
    "launch_ros",
    "lifecycle_msgs",
    "nav_msgs",
    "rcl_interfaces",
    "rclpy",
    "rosgraph_msgs",
    "rosidl_default_generators",
    "rosidl_default_runtime",
    "ament_cmake",
    "sensor_msgs",
    "std_msgs",
    "std_srvs",
    "tf2_msgs",
    "visualization_msgs",
}
# Imported but not run-time dependencies: the build's setuptools, typing-only stubs.
NOT_DEPENDENCIES = {"setuptools", "_typeshed"}
# Extras the robot never needs, each imported only inside ``try: ... except ImportError`` with
# a message saying what to install (checked below): the development set-up installs them.
OPTIONAL = {"ray": "mntf bundle --executor ray, on the machines of a Ray cluster"}


def _imports(package: Path) -> dict[str, str]:
    """Top-level modules the package's code imports (absolute imports) -> one file naming it."""
    files = [*package.glob(f"{package.name}/**/*.py"), *package.glob("launch/*.py")]
    out: dict[str, str] = {}
    for f in files:
        for node in ast.walk(ast.parse(f.read_text(), filename=str(f))):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split(".")[0]
                if top in sys.stdlib_module_names or top in NOT_DEPENDENCIES or top in {package.name, "__future__"}:
                    continue
                if top in OPTIONAL:
                    continue
                out.setdefault(top, str(f.relative_to(ROOT)))
    return out


def _run_depends(package: Path) -> set[str]:
    root = ET.parse(package / "package.xml").getroot()
    return {e.text.strip() for tag in ("depend", "exec_depend") for e in root.iter(tag) if e.text}


def _key(module: str) -> str:
    return THIRD_PARTY[module][0] if module in THIRD_PARTY else module


def _pins() -> dict[str, str]:
    pins = {}
    for line in (ROOT / "requirements.in").read_text().splitlines():
        m = re.match(r"^([A-Za-z0-9_.\-\[\]]+)==(\S+)", line.strip())
        if m:
            pins[m.group(1).split("[")[0].lower()] = m.group(2)
    return pins


def _docker_words(command: str) -> set[str]:
    """Words of every ``RUN`` line that runs ``command`` (apt-get install, pip3 install)."""
    words: set[str] = set()
    for run in re.split(r"\n(?=[A-Z]+ )", DOCKERFILE):
        if run.startswith("RUN") and command in run:
            words |= set(run.replace("\\\n", " ").split())
    return words


@pytest.mark.parametrize("package", PACKAGES, ids=lambda p: p.name)
def test_every_import_is_a_package_xml_dependency(package: Path) -> None:
    declared = _run_depends(package)
    missing = {
        f"{_key(m)} (import {m} in {where})" for m, where in _imports(package).items() if _key(m) not in declared
    }
    assert not missing, f"{package.name}/package.xml lacks: {sorted(missing)}"


def test_the_mapping_knows_every_third_party_import() -> None:
    """A new third-party import must get its rosdep key and install line here first (a ROS
    package outside ros-base: its ros-jazzy-* apt package in the Dockerfile)."""
    apt = _docker_words("apt-get install")
    unknown = {
        f"{m} ({where})"
        for p in PACKAGES
        for m, where in _imports(p).items()
        if m not in THIRD_PARTY
        and m not in ROS_BASE
        and not m.startswith("mntf_")
        and f"ros-jazzy-{m.replace('_', '-')}" not in apt
    }
    assert not unknown, unknown


def test_the_dockerfile_provides_every_dependency() -> None:
    apt, pip, pins = _docker_words("apt-get install"), _docker_words("pip3 install"), _pins()
    by_key = {key: source for key, source in THIRD_PARTY.values()}
    gaps = []
    for package in PACKAGES:
        if f"COPY {package.name} /opt/mntf/{package.name}" not in DOCKERFILE:
            gaps.append(f"{package.name} is not copied into the image")
        for key in sorted(_run_depends(package)):
            if key.startswith("mntf_") or key in ROS_BASE:
                continue
            if key in by_key:
                kind, name = by_key[key].split(":")
                if kind == "apt" and name not in apt:
                    gaps.append(f"{key} ({package.name}): apt package {name} not installed")
                if kind == "pip" and f"{name}=={pins.get(name, '?')}" not in pip:
                    gaps.append(f"{key} ({package.name}): pip {name}=={pins.get(name, '?')} not installed")
            elif f"ros-jazzy-{key.replace('_', '-')}" not in apt:
                gaps.append(f"{key} ({package.name}): neither in ros-base nor installed by apt")
    assert not gaps, gaps


def test_optional_imports_are_guarded() -> None:
    """An optional extra is imported only in a ``try`` that catches ImportError, so the robot
    image, which lacks it, still imports the module."""
    for package in PACKAGES:
        for f in package.glob(f"{package.name}/**/*.py"):
            tree = ast.parse(f.read_text(), filename=str(f))
            guarded: set[int] = set()
            for node in ast.walk(tree):
                if isinstance(node, ast.Try) and any(
                    isinstance(h.type, ast.Name) and h.type.id in ("ImportError", "ModuleNotFoundError")
                    for h in node.handlers
                ):
                    guarded |= {id(n) for stmt in node.body for n in ast.walk(stmt)}
            for node in ast.walk(tree):
                names = (
                    [a.name for a in node.names]
                    if isinstance(node, ast.Import)
                    else [node.module or ""]
                    if isinstance(node, ast.ImportFrom)
                    else []
                )
                if any(n.split(".")[0] in OPTIONAL for n in names):
                    assert id(node) in guarded, f"{f.relative_to(ROOT)}:{node.lineno}: unguarded import of {names}"
