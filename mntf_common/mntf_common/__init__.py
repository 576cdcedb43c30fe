"""Shared pieces of the mntf stack: world I/O, grid maps, parameters and QoS."""
