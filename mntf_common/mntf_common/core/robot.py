"""Facts about the robot every package shares (design notes section 5): the Unitree B1.

One value, so that the simulator's footprint, the planner's check, the trainer's C-space and
the explorer's views cannot drift apart; nodes take it as their parameter default.
"""

from __future__ import annotations

ROBOT_RADIUS = 0.30  # [m] disc bounding the B1's footprint
