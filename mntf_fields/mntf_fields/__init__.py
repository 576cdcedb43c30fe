"""mntf_fields: per-room neural arrival-time fields and their trainer."""
