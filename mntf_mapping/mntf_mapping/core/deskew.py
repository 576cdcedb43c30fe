"""Motion compensation ("deskewing") of a rotating LiDAR's sweep.

A PandarXT-16 sweep takes 0.1 s; at 1.2 m/s and 1.5 rad/s the robot moves 12 cm and turns
8.6 degrees meanwhile, so a sweep placed at one pose smears walls over several 5 cm cells. Each
point carries the time it was measured (the Hesai driver's ``timestamp`` field, float64
seconds); the columns' firing times give, with the odometry interpolated at each of them, one
pose per column (:class:`~mntf_mapping.core.occupancy.ColumnPoses`), from which the mapper
integrates every column (its hits and its free ray).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

SWEEP_MAX = 1.0  # [s] longest plausible sweep: timestamps spread wider are not one sweep


def column_times(stamps: npt.NDArray[np.float64], columns: int, header_stamp: float) -> npt.NDArray[np.float64] | None:
    """Each column's firing time [s] (the median of its points' times) from per-point times,
    absolute (Hesai) or offsets from the header stamp (drivers that write relative times).

    None when the times cannot be one sweep: non-finite, spread over more than ``SWEEP_MAX``,
    or neither near the header stamp nor small offsets from it.
    """
    if columns <= 0 or len(stamps) % columns:
        return None
    t = np.median(np.asarray(stamps, dtype=np.float64).reshape(columns, -1), axis=1)
    if not np.all(np.isfinite(t)) or float(t.max() - t.min()) > SWEEP_MAX:
        return None
    if abs(float(np.median(t)) - header_stamp) <= SWEEP_MAX:
        return t
    if float(t.min()) >= 0.0 and float(t.max()) <= SWEEP_MAX:
        return t + header_stamp
    return None
