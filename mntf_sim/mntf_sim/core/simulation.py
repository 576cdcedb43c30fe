"""The simulated robot in its world: body physics at a fixed rate, a LiDAR sweep every 1/rate.

Time is simulated: :meth:`Simulation.step` advances it by exactly one physics period, so a
run is reproducible for a given seed and command sequence, however fast the host runs it. The
node paces steps against the wall clock by ``real_time_factor`` (0: as fast as possible).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from mntf_common.core.grid import GridMap
from mntf_sim.core.lidar import LidarOptions, Scene, sweep
from mntf_sim.core.robot import Body, RobotOptions


@dataclass(frozen=True)
class SimOptions:
    physics_rate: float = 50.0  # [Hz] body steps and odometry messages per simulated second
    lidar: LidarOptions = field(default_factory=LidarOptions)
    robot: RobotOptions = field(default_factory=RobotOptions)
    seed: int = 0
    # Each LiDAR column cast from the pose the robot had when it fired (a real rotating LiDAR
    # on a moving robot); False holds the sweep-end pose for the whole sweep.
    motion_distortion: bool = True


def auto_start(grid: GridMap, heights: npt.NDArray[np.float32], radius: float) -> tuple[float, float, float]:
    """A deterministic start: the free cell farthest from any obstacle."""
    from scipy import ndimage

    solid = (heights > 0) | (grid.data != 0)
    edt = ndimage.distance_transform_edt(~solid)
    r, c = np.unravel_index(int(np.argmax(edt)), edt.shape)
    x, y = grid.cell_to_world(r, c)
    return float(x), float(y), 0.0


class Simulation:
    def __init__(
        self, scene: Scene, opts: SimOptions, start: tuple[float, float, float] | None = None, t0: float = 0.0
    ) -> None:
        self.scene = scene
        self.opts = opts
        pose = start if start is not None else auto_start(scene.grid, scene.heights, opts.robot.radius)
        self.body = Body(scene.grid, pose, opts.robot)
        self.dt = 1.0 / opts.physics_rate
        self.steps = 0
        self.t0 = t0
        self.sweeps = 0
        self._steps_per_sweep = max(1, int(round(opts.physics_rate / opts.lidar.rate_hz)))
        self._rng = np.random.default_rng(opts.seed)
        # True poses of the last sweep period (and one before), for motion-distorted sweeps.
        self._history: deque[tuple[float, float, float, float]] = deque(maxlen=self._steps_per_sweep + 2)
        self._remember()

    def _remember(self) -> None:
        st = self.body.state
        self._history.append((self.time, st.x, st.y, st.yaw))

    @property
    def time(self) -> float:
        """[s] simulated time now."""
        return self.t0 + self.steps * self.dt

    def step(self) -> bool:
        """One physics period; True when a LiDAR sweep starts at the new time."""
        self.body.step(self.dt)
        self.steps += 1
        self._remember()
        return self.steps % self._steps_per_sweep == 0

    @property
    def sweep_start(self) -> float:
        """[s] when the sweep that ends now began (its first column; the cloud's stamp)."""
        return self.time - 1.0 / self.opts.lidar.rate_hz

    def sweep(self) -> npt.NDArray[np.void]:
        """The sweep of the last LiDAR period, stamped from :attr:`sweep_start`; each column
        cast from the robot's pose when it fired (interpolated between physics steps)."""
        lo = self.opts.lidar
        t0 = self.sweep_start
        s = self.body.state
        poses = None
        if self.opts.motion_distortion and len(self._history) > 1:
            h = np.array(self._history)
            col_t = t0 + np.arange(lo.columns) / (lo.columns * lo.rate_hz)
            poses = np.column_stack(
                [
                    np.interp(col_t, h[:, 0], h[:, 1]),
                    np.interp(col_t, h[:, 0], h[:, 2]),
                    np.interp(col_t, h[:, 0], np.unwrap(h[:, 3])),
                ]
            )
        pts = sweep(self.scene, (s.x, s.y, s.yaw), lo, t0, self._rng, poses)
        self.sweeps += 1
        return pts

    def lidar_in_base(self) -> tuple[float, float, float, float]:
        lo = self.opts.lidar
        return lo.mount_x, lo.mount_y, lo.mount_z, lo.mount_yaw


def yaw_wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))
