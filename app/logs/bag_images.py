"""ROS 2 camera messages as the robot's images: ``sensor_msgs/Image`` in the common 8-bit
encodings and ``sensor_msgs/CompressedImage`` (JPEG, PNG), kept as their bytes until they are
decoded where they are used (a replay's worker, a topic camera's thread)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from app.logs.messages import EncodedImage

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED_IMAGE = "sensor_msgs/msg/CompressedImage"
IMAGE_TYPES = (IMAGE, COMPRESSED_IMAGE)
_RAW_ENCODINGS = {"bgr8": (3, None), "rgb8": (3, cv2.COLOR_RGB2BGR),
                  "bgra8": (4, cv2.COLOR_BGRA2BGR), "rgba8": (4, cv2.COLOR_RGBA2BGR),
                  "mono8": (1, cv2.COLOR_GRAY2BGR), "8UC1": (1, cv2.COLOR_GRAY2BGR),
                  "8UC3": (3, None)}


@dataclass(frozen=True)
class RawImage:
    """A ``sensor_msgs/Image`` still as its bytes, for converting where it is used."""

    height: int
    width: int
    encoding: str
    step: int
    data: np.ndarray  # uint8

    def decode(self) -> np.ndarray:
        """The BGR image; raises ValueError for an encoding not read or a short buffer."""
        if self.encoding not in _RAW_ENCODINGS:
            raise ValueError(f"image encoding {self.encoding!r} not read (only "
                             + ", ".join(_RAW_ENCODINGS) + ")")
        channels, conversion = _RAW_ENCODINGS[self.encoding]
        row = self.width * channels
        step = self.step or row
        if step < row or self.data.size < step * self.height:
            raise ValueError(f"{self.encoding} image of {self.width}x{self.height} "
                             f"needs {step * self.height} bytes, has {self.data.size}")
        rows = self.data[: step * self.height].reshape(self.height, step)[:, :row]
        image = rows.reshape(self.height, self.width, channels)
        return (np.ascontiguousarray(image) if conversion is None
                else cv2.cvtColor(image, conversion))


def image_of(msg: Any, ros_type: str) -> EncodedImage | RawImage:
    """An Image or CompressedImage message (of ``ros_type``) as its bytes, not decoded."""
    data = np.asarray(msg.data, dtype=np.uint8)
    if ros_type == COMPRESSED_IMAGE:
        return EncodedImage(data)
    return RawImage(int(msg.height), int(msg.width), str(msg.encoding), int(msg.step), data)
