"""Rerun views of frames and predictions: the frame logger, its blueprint, frame selection,
synthetic occlusion and the review's library side."""

from roar_lab.viz.blueprint import ModelView, frame_blueprint
from roar_lab.viz.frame_logger import (FrameLogger, FrameLoggerConfig, log_epoch_scalars,
                                       open_recording)
from roar_lab.viz.outputs import FrameOutputs, model_frame_outputs
from roar_lab.viz.review import ReviewModel, log_episode_review, log_occlusion_sweep
from roar_lab.viz.selection import FrameRange, SelectionConfig, frames_to_show, select_frames
from roar_lab.viz.synthetic_occlusion import SyntheticOcclusion, occlude_last

__all__ = [
    "FrameLogger", "FrameLoggerConfig", "FrameOutputs", "FrameRange", "ModelView", "ReviewModel",
    "SelectionConfig", "SyntheticOcclusion", "frame_blueprint", "frames_to_show",
    "log_episode_review", "log_epoch_scalars", "log_occlusion_sweep", "model_frame_outputs",
    "occlude_last", "open_recording", "select_frames",
]
