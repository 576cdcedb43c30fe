"""mntf_explorer: frontier exploration with backtracking, and the path follower."""
