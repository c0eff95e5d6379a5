"""Where the Hydra configuration tree lives, and composing a config from it outside a run.

The tree is the checkout's top-level ``conf/``, installed as the package ``roar_lab.conf``: an
editable checkout and a wheel read the same files through ``pkg://roar_lab.conf``.
"""

from __future__ import annotations

from importlib import resources
from importlib.resources.abc import Traversable

from hydra import compose, initialize_config_module
from hydra.core.global_hydra import GlobalHydra
from omegaconf import DictConfig

CONFIG_MODULE = "roar_lab.conf"
CONFIG_PATH = f"pkg://{CONFIG_MODULE}"  # for @hydra.main


def config_files() -> Traversable:
    """The configuration tree (a folder of YAML groups)."""
    return resources.files(CONFIG_MODULE)


def compose_config(name: str, overrides: list[str] | tuple[str, ...] = ()) -> DictConfig:
    """``name`` (e.g. "train") composed with ``overrides``, as ``python -m roar_lab.NAME`` would."""
    GlobalHydra.instance().clear()
    with initialize_config_module(config_module=CONFIG_MODULE, version_base="1.3"):
        return compose(config_name=name, overrides=list(overrides))
