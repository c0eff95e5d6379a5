"""Static int8 quantisation of an exported ONNX step with ONNX Runtime's quantiser.

Only the convolutions are quantised (the ResNet-18 trunk and the path encoder: nearly all of the
step's arithmetic); the fusion, the attention and the recurrent state stay float32, because
quantising them too let the error build up along the recurrence (at the `cpu` scale the test
PR-AUC fell from 0.656 to 0.480). Calibration runs the fp32 model over frames of many episodes (as
the Detector pre-processes them, the state carried from each episode's start). Weights are
quantised to signed int8 per channel, activations to unsigned int8 per tensor, in QDQ form: the
U8S8 pair that ONNX Runtime's x86 kernels run with VNNI or AMX (signed activations fall back to
slower kernels there: 21 ms against 7 ms for ROAR's step on the 2-core machine here).
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterable, Iterator

import numpy as np
from onnxruntime.quantization import CalibrationDataReader, QuantFormat, QuantType, quantize_static
from onnxruntime.quantization.shape_inference import quant_pre_process

from roar_lab.data.episode import EpisodeReader
from roar_lab.detect.detector import Detector, DetectorConfig
from roar_lab.detect.errors import DetectorInputError
from roar_lab.models.interface import StepInputs, StepModel

QUANTISED_OPS = ["Conv"]  # module docstring


def calibration_inputs(model: StepModel, config: DetectorConfig, episodes: list[Path],
                       max_frames: int) -> Iterator[StepInputs]:
    """The model's inputs at the first frames of each episode (state from the frames before), the
    same number from each, `max_frames` in all; a frame the detector refuses is skipped."""
    detector = Detector(model, config)
    per_episode = max(1, -(-max_frames // max(len(episodes), 1)))
    given = 0
    for path in episodes:
        detector.reset()
        with EpisodeReader(path) as reader:
            for index, frame in enumerate(reader.frames()):
                if given >= max_frames:
                    return
                if index >= per_episode:
                    break
                stamp_s = frame.timestamp_ns * 1e-9
                detector.update_drive_mode(config.autonomous_mode)
                try:
                    detector.update_image(frame.jpeg, stamp_s)
                    detector.update_scan(frame.lidar_ranges_m, stamp_s)
                    detector.update_path(frame.path_xy, stamp_s)
                    inputs = detector.model_inputs()
                    detector.tick(stamp_s)
                except DetectorInputError:
                    continue
                given += 1
                yield inputs


class _StepCalibration(CalibrationDataReader):
    """ONNX Runtime's calibration reader over StepInputs."""

    def __init__(self, input_names: tuple[str, ...], inputs: Iterable[StepInputs]):
        self.names, self.inputs = input_names, iter(inputs)

    def get_next(self) -> dict[str, np.ndarray] | None:
        inputs = next(self.inputs, None)
        if inputs is None:
            return None
        return {name: getattr(inputs, name).cpu().numpy().astype(np.float32)
                for name in self.names}


def quantize_int8(fp32: Path, out: Path, input_names: tuple[str, ...],
                  calibration: Iterable[StepInputs]) -> Path:
    """`fp32` statically quantised to int8 (QDQ) into `out`, calibrated on `calibration`."""
    reader = _StepCalibration(input_names, calibration)
    prepared = out.with_name("prepared.onnx")
    quant_pre_process(str(fp32), str(prepared))
    quantize_static(str(prepared), str(out), reader, quant_format=QuantFormat.QDQ,
                    per_channel=True, activation_type=QuantType.QUInt8,
                    weight_type=QuantType.QInt8, op_types_to_quantize=QUANTISED_OPS)
    return out
