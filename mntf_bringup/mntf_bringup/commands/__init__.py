"""Subcommands of the mntf command line; each module has add_parser() and run()."""
