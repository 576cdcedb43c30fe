"""mntf_sim: simulated B1 + PandarXT-16, world generator, bag record and replay."""
