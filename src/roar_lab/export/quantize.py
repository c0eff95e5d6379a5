"""Static int8 quantisation of an exported ONNX step with ONNX Runtime's quantiser.

Only the convolutions are quantised (the ResNet-18 trunk and the path encoder: nearly all of the
step's arithmetic); the fusion, the attention and the recurrent state stay float32, because
quantising them too let the error build up along the recurrence (at the `cpu` scale the test
PR-AUC fell from 0.656 to 0.480). Calibration frames come from `calibration.py`. Weights are
quantised to signed int8 per channel, activations to unsigned int8 per tensor, in QDQ form: the
U8S8 pair that ONNX Runtime's x86 kernels run with VNNI or AMX (signed activations fall back to
slower kernels there: 21 ms against 7 ms for ROAR's step on the 2-core machine here).
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterable

import numpy as np
from onnxruntime.quantization import CalibrationDataReader, QuantFormat, QuantType, quantize_static
from onnxruntime.quantization.shape_inference import quant_pre_process

from roar_lab.models.interface import StepInputs

QUANTISED_OPS = ["Conv"]  # module docstring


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
