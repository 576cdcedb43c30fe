"""mntf_mapping: occupancy mapping, room segmentation and the navigation graph."""
