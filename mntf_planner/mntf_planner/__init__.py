"""mntf_planner: path planning over the navigation graph and the rooms' time fields."""
