"""The detector's output file: one MCAP with the outputs per frame next to copies of the inputs.

Topics (JSON with a jsonschema each, so Foxglove and the mcap readers decode them):
    /ad/prob_of_failure   {episode, frame, prob_of_failure (the discounted score), failure_probs,
                           occlusion_probs}
    /ad/alarm             {episode, frame, alarm, autonomous, degraded, reasons, latency_ms}
    /ad/input_error       {episode, frame, input, error, message}: a message the detector refused
The episode messages (camera, scan, path, labels, truth) are copied byte for byte under their own
topics and schemas (docs/episode_format.md). The `detector` metadata record names the source
episodes and the settings. The file is written to a temporary name and renamed when complete.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from roar_lab.data.episode import EPISODE_JSON, EPISODE_PROTOBUF, McapFileWriter
from roar_lab.detect.detector import DetectorResult

TOPIC_PROBABILITY = "/ad/prob_of_failure"
TOPIC_ALARM = "/ad/alarm"
TOPIC_INPUT_ERROR = "/ad/input_error"
METADATA_NAME = "detector"

PROBABILITY_SCHEMA = {
    "title": "roar_lab.ProbOfFailure",
    "type": "object",
    "properties": {
        "episode": {"type": "string"},
        "frame": {"type": "integer"},
        "prob_of_failure": {"type": "number", "description": "discounted score in [0, 1]"},
        "failure_probs": {"type": "array", "items": {"type": "number"}},
        "occlusion_probs": {"type": "object", "additionalProperties": {"type": "number"}},
    },
    "required": ["episode", "frame", "prob_of_failure", "failure_probs"],
}
ALARM_SCHEMA = {
    "title": "roar_lab.Alarm",
    "type": "object",
    "properties": {
        "episode": {"type": "string"},
        "frame": {"type": "integer"},
        "alarm": {"type": "boolean"},
        "autonomous": {"type": "boolean"},
        "degraded": {"type": "boolean"},
        "reasons": {"type": "array", "items": {"type": "string"}},
        "latency_ms": {"type": "number"},
    },
    "required": ["episode", "frame", "alarm", "degraded"],
}
INPUT_ERROR_SCHEMA = {
    "title": "roar_lab.InputError",
    "type": "object",
    "properties": {
        "episode": {"type": "string"},
        "frame": {"type": "integer"},
        "input": {"type": "string"},
        "error": {"type": "string", "description": "the DetectorInputError subclass"},
        "message": {"type": "string"},
    },
    "required": ["episode", "frame", "error", "message"],
}
OUTPUT_SCHEMAS = {TOPIC_PROBABILITY: PROBABILITY_SCHEMA, TOPIC_ALARM: ALARM_SCHEMA,
                  TOPIC_INPUT_ERROR: INPUT_ERROR_SCHEMA}


def _json(payload: dict[str, Any]) -> bytes:
    return json.dumps(payload, separators=(",", ":")).encode()


class DetectorOutputWriter(McapFileWriter):
    """Context manager; an exception inside the block removes the temporary file."""

    def __init__(self, path: str | Path, metadata: dict[str, Any]):
        super().__init__(path, EPISODE_PROTOBUF, {**EPISODE_JSON, **OUTPUT_SCHEMAS},
                         "roar_lab.detect")
        self.metadata = metadata
        self._sequence = 0

    def _add(self, topic: str, log_time_ns: int, data: bytes) -> None:
        self.add_message(topic, log_time_ns, data, sequence=self._sequence)
        self._sequence += 1

    def add_inputs(self, log_time_ns: int, payloads: dict[str, bytes]) -> None:
        """Copy one frame's episode messages (topic -> payload, as EpisodeReader.raw_frames)."""
        for topic, payload in payloads.items():
            if topic in self._channels:
                self._add(topic, log_time_ns, payload)

    def add_result(self, log_time_ns: int, episode: str, frame: int, result: DetectorResult,
                   latency_s: float) -> None:
        self._add(TOPIC_PROBABILITY, log_time_ns, _json({
            "episode": episode, "frame": frame, "prob_of_failure": result.score,
            "failure_probs": [float(p) for p in result.failure_probs],
            "occlusion_probs": result.occlusion_probs}))
        self._add(TOPIC_ALARM, log_time_ns, _json({
            "episode": episode, "frame": frame, "alarm": result.alarm,
            "autonomous": result.autonomous, "degraded": result.degraded,
            "reasons": list(result.reasons), "latency_ms": 1e3 * latency_s}))

    def add_input_error(self, log_time_ns: int, episode: str, frame: int, input_name: str,
                        error: Exception) -> None:
        self._add(TOPIC_INPUT_ERROR, log_time_ns, _json({
            "episode": episode, "frame": frame, "input": input_name,
            "error": type(error).__name__, "message": str(error)}))

    def close(self) -> Path:
        return self.finish(METADATA_NAME, {key: json.dumps(value)
                                           for key, value in self.metadata.items()})
