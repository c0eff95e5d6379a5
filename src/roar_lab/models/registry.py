"""Config name -> model constructor (plain keyword arguments, e.g. horizon=10, ablation="no_state")."""

from functools import partial
from typing import Callable

from torch import nn

from .cnn_lstm import CNNLSTM
from .graph_fusion import GraphFusion
from .interface import StepModel
from .nmfnet import NMFNet
from .paad import PAAD
from .roar import ROAR

MODELS: dict[str, Callable[..., StepModel]] = {
    "roar": ROAR,
    "io_roar": partial(ROAR, image_only=True),
    "paad": PAAD,
    "cnn_lstm": CNNLSTM,
    "nmfnet": NMFNet,
    "graph_fusion": GraphFusion,
}


def build_model(name: str, **kwargs) -> StepModel:
    """Build the model registered as ``name`` with constructor keyword arguments ``kwargs``."""
    if name not in MODELS:
        raise ValueError(f"unknown model {name!r}; known: {', '.join(MODELS)}")
    return MODELS[name](**kwargs)


def count_parameters(model: nn.Module) -> int:
    """All parameters, frozen ones included."""
    return sum(parameter.numel() for parameter in model.parameters())
