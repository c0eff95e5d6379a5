"""The Hydra configuration tree, shipped in the wheel as ``roar_lab.conf`` (read as
``pkg://roar_lab.conf``); see docs/training.md for its groups."""
