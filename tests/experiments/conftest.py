"""Fixtures: the shared tiny ROAR run."""

from viz.trained_run import trained_run  # noqa: F401  (a fixture)
