"""mntf_bringup: the mntf command, the process launcher and the stack configuration."""
