"""The layout a user sees on opening a recording: camera, scan, predictions and attention at once.

One tab per episode prefix; in each, the camera and the scan on top, the failure scores and the
occlusion probabilities of all models against the labels in the middle, and one column per model
(probabilities per horizon step against the labels, attention heat map, state norm) at the bottom,
so several models sit side by side on the same frames. A synthetic-occlusion sweep gets a tab of its
own (last-frame score against k, then one sub-tab per k); a last tab plots the per-epoch metrics.
The time panel opens on the `frame` timeline.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import rerun.blueprint as rrb

from roar_lab.models.interface import StepModel
from roar_lab.viz.frame_logger import FRAME_TIMELINE, METRICS_PREFIX, entity

PROBABILITY_AXIS = rrb.ScalarAxis(range=(0.0, 1.0))


@dataclass(frozen=True)
class ModelView:
    """What the layout shows for one model, named as in the frame logger's `models/<name>`."""

    name: str
    occlusion: bool = True
    attention: bool = True
    state: bool = True

    @classmethod
    def of(cls, name: str, model: StepModel, reset_state: bool = False) -> "ModelView":
        """The views of `model`; run in reset-state mode it has no state to plot."""
        return cls(name, occlusion=model.predicts_occlusion, attention=bool(model.attention_tokens),
                   state=model.is_recurrent and not reset_state)


def episode_layout(prefix: str, models: Sequence[ModelView],
                   columns: Sequence[ModelView] | None = None) -> rrb.Container:
    """Camera, scan, the scores of `models`, and a column for each of `columns` (default: models)."""
    sensors = rrb.Horizontal(
        rrb.Spatial2DView(origin=entity(prefix, "camera"), name="camera + planned path"),
        rrb.Spatial2DView(origin=entity(prefix, "scan"), name="LiDAR (robot frame, forward up)"),
    )
    model_paths = [entity(prefix, "models", model.name) for model in models]
    summary = rrb.Horizontal(
        rrb.TimeSeriesView(name="failure score", axis_y=PROBABILITY_AXIS, contents=[
            entity(prefix, "labels/failure_score"),
            *(entity(path, "failure/score") for path in model_paths)]),
        rrb.TimeSeriesView(name="occlusion", axis_y=PROBABILITY_AXIS, contents=[
            entity(prefix, "labels/occlusion"),
            *(entity(path, "occlusion/probs")
              for path, model in zip(model_paths, models) if model.occlusion)]),
    )
    columns = [model_column(prefix, model) for model in (models if columns is None else columns)]
    rows = [sensors, summary] + ([rrb.Horizontal(*columns)] if columns else [])
    return rrb.Vertical(*rows, row_shares=[2, 1, 2][:len(rows)], name=prefix.strip("/") or "episode")


def model_column(prefix: str, model: ModelView) -> rrb.Container:
    path = entity(prefix, "models", model.name)
    views = [rrb.TimeSeriesView(name=f"{model.name}: p per horizon step", axis_y=PROBABILITY_AXIS,
                                contents=[entity(path, "failure/probs"),
                                          entity(prefix, "labels/failure")])]
    if model.attention:
        views.append(rrb.TensorView(origin=entity(path, "attention/mean"),
                                    name=f"{model.name}: attention (heads averaged)"))
    if model.state:
        views.append(rrb.TimeSeriesView(origin=entity(path, "state"), name=f"{model.name}: state norm"))
    return rrb.Vertical(*views, name=model.name)


def metrics_layout(prefix: str = METRICS_PREFIX) -> rrb.View:
    return rrb.TimeSeriesView(origin=prefix, name="per-epoch metrics")


def sweep_layout(prefix: str, ks: Sequence[int], models: Sequence[ModelView]) -> rrb.Container:
    """A synthetic-occlusion sweep of `prefix`: last-frame scores against k, then a tab per k."""
    summary = rrb.TimeSeriesView(origin=entity(prefix, "occlusion_sweep"), axis_y=PROBABILITY_AXIS,
                                 name="last-frame score vs occluded frames k")
    per_k = rrb.Tabs(*(episode_layout(entity(prefix, f"occluded_last_{k:02d}"), models) for k in ks))
    return rrb.Vertical(summary, per_k, row_shares=[1, 4],
                        name=f"{prefix.strip('/')}: synthetic occlusion")


def frame_blueprint(episode_prefixes: Sequence[str], models: Sequence[ModelView],
                    with_metrics: bool = False, columns: Sequence[ModelView] | None = None,
                    sweeps: Mapping[str, Sequence[int]] | None = None) -> rrb.Blueprint:
    """Tabs of `episode_layout` (model columns: `columns`, default all models), a tab per
    synthetic-occlusion sweep ({episode prefix: ks}), and the per-epoch metrics when `with_metrics`."""
    tabs = [episode_layout(prefix, models, columns) for prefix in episode_prefixes]
    tabs += [sweep_layout(prefix, ks, models) for prefix, ks in (sweeps or {}).items()]
    if with_metrics:
        tabs.append(metrics_layout())
    return rrb.Blueprint(rrb.Tabs(*tabs), rrb.BlueprintPanel(state="collapsed"),
                         rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(state="expanded", timeline=FRAME_TIMELINE))
