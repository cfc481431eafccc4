"""What the camera node publishes, without ROS: calibration, size policy, frame pacing.

A :class:`CameraStream` wraps a :class:`~rgbsq.perception.sources.FrameSource` and hands out
frames that match the calibration: a frame of another size is either refused with
:class:`FrameSizeError` (policy ``"error"``) or resized to the calibrated size (``"resize"``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from rgbsq.errors import ConfigError
from rgbsq.perception.camera import CameraIntrinsics
from rgbsq.perception.errors import PerceptionInputError
from rgbsq.perception.sources import FrameSource

# sensor_msgs/CameraInfo distortion models and their number of coefficients (REP-104)
DISTORTION_MODELS = {"plumb_bob": 5, "rational_polynomial": 8, "equidistant": 4}
SIZE_POLICIES = ("error", "resize")


class FrameSizeError(PerceptionInputError):
    """A frame's size differs from the calibrated image size."""


@dataclass(frozen=True)
class CameraCalibration:
    """Intrinsics plus lens distortion of the raw (unrectified) images.

    Attributes:
        intrinsics: pinhole K [px] and image size [px].
        distortion: the coefficients of ``distortion_model`` (plumb_bob: k1, k2, t1, t2, k3);
            empty means no distortion (all zeros).
        distortion_model: ``plumb_bob`` (5), ``rational_polynomial`` (8) or ``equidistant`` (4).
    """

    intrinsics: CameraIntrinsics
    distortion: tuple[float, ...] = ()
    distortion_model: str = "plumb_bob"

    def __post_init__(self) -> None:
        if self.distortion_model not in DISTORTION_MODELS:
            raise ConfigError(
                f"distortion model {self.distortion_model!r} is not supported; allowed: "
                f"{', '.join(DISTORTION_MODELS)}"
            )
        n = DISTORTION_MODELS[self.distortion_model]
        d = tuple(float(v) for v in self.distortion) or (0.0,) * n
        if len(d) != n:
            raise ConfigError(
                f"{self.distortion_model} needs {n} distortion coefficients, got {len(d)}: {d}"
            )
        if not all(np.isfinite(d)):
            raise ConfigError(f"distortion coefficients must be finite, got {d}")
        object.__setattr__(self, "distortion", d)

    @classmethod
    def from_values(
        cls,
        fx: float,
        fy: float,
        cx: float,
        cy: float,
        width: int,
        height: int,
        distortion: Sequence[float] = (),
        distortion_model: str = "plumb_bob",
    ) -> CameraCalibration:
        """From the node's parameters; invalid intrinsics raise :class:`ConfigError`."""
        try:
            intrinsics = CameraIntrinsics(fx, fy, cx, cy, width, height)
        except PerceptionInputError as error:
            raise ConfigError(f"invalid camera calibration: {error}") from None
        return cls(intrinsics, tuple(distortion), distortion_model)

    @property
    def P(self) -> np.ndarray:
        """(3, 4) projection matrix [K | 0] [px] of a monocular camera (no rectification)."""
        return np.hstack([self.intrinsics.K, np.zeros((3, 1))])


def fit_to_size(rgb: np.ndarray, width: int, height: int, policy: str = "error") -> np.ndarray:
    """Return ``rgb`` (H, W, 3) uint8 as a ``height`` x ``width`` image under ``policy``.

    ``"error"`` raises :class:`FrameSizeError` when the size differs; ``"resize"`` scales the
    image to the size (area interpolation when shrinking, linear when enlarging; the aspect
    ratio is not kept, so the calibration must describe the resized image).
    """
    if policy not in SIZE_POLICIES:
        raise ConfigError(
            f"size policy {policy!r} is unknown; allowed: {', '.join(SIZE_POLICIES)}"
        )
    h, w = rgb.shape[:2]
    if (w, h) == (width, height):
        return rgb
    if policy == "error":
        raise FrameSizeError(
            f"frame is {w}x{h} px but the calibration is for {width}x{height} px; set the "
            f"calibration (width, height, fx, fy, cx, cy) for this source or "
            f"size_mismatch:=resize"
        )
    shrink = w * h > width * height
    interpolation = cv2.INTER_AREA if shrink else cv2.INTER_LINEAR
    return cv2.resize(rgb, (width, height), interpolation=interpolation)


class CameraStream:
    """Frames of a source at the calibrated size, and whether the source is exhausted.

    Args:
        source: the frame source (owned: :meth:`close` closes it).
        width, height: the calibrated image size [px].
        size_policy: ``"error"`` or ``"resize"`` (see :func:`fit_to_size`).
        finite: whether an empty read means the source is exhausted (video, folder); a live
            device that gives no frame is not exhausted, the next read tries again.
    """

    def __init__(
        self, source: FrameSource, width: int, height: int, size_policy: str, finite: bool = True
    ) -> None:
        if size_policy not in SIZE_POLICIES:
            raise ConfigError(
                f"size_mismatch {size_policy!r} is unknown; allowed: {', '.join(SIZE_POLICIES)}"
            )
        self.source = source
        self.width, self.height = int(width), int(height)
        self.size_policy = size_policy
        self.finite = finite
        self.frames_read = 0
        self.exhausted = False

    def read(self) -> np.ndarray | None:
        """The next frame, RGB uint8 (height, width, 3); None when the source gave none.

        Raises :class:`FrameSizeError` for a frame of another size under policy ``"error"``
        (the stream goes on with the next frame at the next call).
        """
        if self.exhausted:
            return None
        frame = self.source.read()
        if frame is None:
            self.exhausted = self.finite
            return None
        self.frames_read += 1
        return fit_to_size(frame, self.width, self.height, self.size_policy)

    def frame_age_s(self) -> float:
        """How long ago the frame last read came out of the source [s]: 0 for sources that
        make frames on read (video, folder), the time since a live device delivered it."""
        frame_time = getattr(self.source, "frame_time", None)
        if frame_time is None:
            return 0.0
        return max(0.0, self.source.clock() - frame_time)

    def close(self) -> None:
        self.source.close()
