"""Fixtures of the model-database tests (synthetic views, see db_synthetic.py)."""

from db_synthetic import rng, views  # noqa: F401  (pytest fixtures)
