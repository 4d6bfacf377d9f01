"""JSON schemas of the robot log's channels: Foxglove's well-known image and audio schemas,
and the robot's own joints, tracks, decisions and voice activity."""

from __future__ import annotations

from typing import Any

_TIME = {"type": "object", "title": "time", "properties": {
    "sec": {"type": "integer", "minimum": 0},
    "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}}}
_NUM3 = {"type": "array", "items": {"type": "number"}}
SCHEMAS: dict[str, dict[str, Any]] = {
    "foxglove.CompressedImage": {"title": "foxglove.CompressedImage", "type": "object",
                                 "properties": {
        "timestamp": _TIME, "frame_id": {"type": "string"},
        "data": {"type": "string", "contentEncoding": "base64"},
        "format": {"type": "string"}},
        "required": ["timestamp", "frame_id", "data", "format"]},
    "foxglove.RawAudio": {"title": "foxglove.RawAudio", "type": "object", "properties": {
        "timestamp": _TIME, "data": {"type": "string", "contentEncoding": "base64"},
        "format": {"type": "string"}, "sample_rate": {"type": "integer", "minimum": 0},
        "number_of_channels": {"type": "integer", "minimum": 0}},
        "required": ["timestamp", "data", "format", "sample_rate", "number_of_channels"]},
    "robotinho.Joints": {"title": "robotinho.Joints", "type": "object", "properties": {
        "stamp_s": {"type": "number"}, "names": {"type": "array", "items": {"type": "string"}},
        "positions_rad": {"type": "array", "items": {"type": "number"}},
        "commands_rad": {"type": "array", "items": {"type": "number"}}}},
    "robotinho.Tracks": {"title": "robotinho.Tracks", "type": "object", "properties": {
        "stamp_s": {"type": "number"}, "persons": {"type": "array", "items": {
            "type": "object", "properties": {
                "track_id": {"type": "integer"}, "position_m": _NUM3,
                "status": {"type": "string"}, "speaking": {"type": "boolean"},
                "kind": {"type": "string", "enum": ["face", "voice"]}}}}}},
    "robotinho.Decision": {"title": "robotinho.Decision", "type": "object", "properties": {
        "stamp_s": {"type": "number"}, "gaze": {"type": "object", "properties": {
            "kind": {"type": "string"}, "name": {"type": ["string", "null"]},
            "reason": {"type": "string"}, "position_m": _NUM3,
            "track_id": {"type": ["integer", "null"]}}},
        "pointing": {"type": ["string", "null"]}, "utterance": {"type": ["string", "null"]}}},
    "robotinho.Voice": {"title": "robotinho.Voice", "type": "object", "properties": {
        "stamp_s": {"type": "number"}, "voiced": {"type": "boolean"},
        "sound": {"type": ["object", "null"], "properties": {
            "stamp_s": {"type": "number"}, "azimuth_rad": {"type": "number"},
            "cone_angle_rad": {"type": "number"}, "sigma_rad": {"type": "number"}}}}},
}
