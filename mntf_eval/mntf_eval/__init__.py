"""Evaluation of mntf (paper Sec. V, Tables I and II); the algorithms live in ``core/``."""
