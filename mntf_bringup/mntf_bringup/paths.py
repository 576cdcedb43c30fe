"""Where installed packages keep their executables, configs and shared data."""

from __future__ import annotations

from pathlib import Path

from ament_index_python.packages import PackageNotFoundError, get_package_prefix, get_package_share_directory

from mntf_bringup.errors import StackError


def share_dir(package: str) -> Path:
    try:
        return Path(get_package_share_directory(package))
    except PackageNotFoundError:
        raise StackError(f"package '{package}' is not installed; source ros2_ws/install/setup.bash") from None


def executable(package: str, name: str) -> Path:
    try:
        path = Path(get_package_prefix(package)) / "lib" / package / name
    except PackageNotFoundError:
        raise StackError(f"package '{package}' is not installed; source ros2_ws/install/setup.bash") from None
    if not path.exists():
        raise StackError(f"{path}: executable '{name}' of package '{package}' not found")
    return path


def node_params_file(package: str, name: str) -> Path | None:
    p = share_dir(package) / "config" / f"{name}.yaml"
    return p if p.is_file() else None


def node_config(package: str, name: str) -> type | None:
    """The config dataclass node ``name`` of ``package`` declares its parameters from
    (``NODE_CONFIG`` of ``<package>.nodes.<name>_node``), or None without one."""
    import importlib

    try:
        module = importlib.import_module(f"{package}.nodes.{name}_node")
    except ImportError:
        return None
    cls = getattr(module, "NODE_CONFIG", None)
    return cls if isinstance(cls, type) else None


def stack_file() -> Path:
    return share_dir("mntf_bringup") / "config" / "stack.yaml"


def default_world() -> Path:
    """The world shipped with the product (a generated 10-room building)."""
    return share_dir("mntf_sim") / "worlds" / "default.yaml"
