"""Rerun views of frames and predictions: the frame logger, its blueprint, frame selection and
synthetic occlusion (the review's use of them is `roar_lab.review.episodes`)."""

from roar_lab.viz.blueprint import ModelView, frame_blueprint
from roar_lab.viz.frame_logger import (FrameLogger, FrameLoggerConfig, log_epoch_scalars,
                                       open_recording)
from roar_lab.viz.outputs import FrameOutputs, model_frame_outputs
from roar_lab.viz.selection import FrameRange, SelectionConfig, frames_to_show, select_frames
from roar_lab.viz.synthetic_occlusion import SyntheticOcclusion, occlude_last

__all__ = [
    "FrameLogger", "FrameLoggerConfig", "FrameOutputs", "FrameRange", "ModelView",
    "SelectionConfig", "SyntheticOcclusion", "frame_blueprint", "frames_to_show",
    "log_epoch_scalars", "model_frame_outputs", "occlude_last", "open_recording", "select_frames",
]
