"""Frame sources for the camera node: an OpenCV capture device, a video file, a folder of images.

Every source yields RGB uint8 (H, W, 3) frames from :meth:`read`, ``None`` once exhausted (when
not looping). A missing device, file or folder raises :class:`MissingResourceError` at
construction, not at the first read.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Protocol, runtime_checkable

import cv2
import numpy as np

from rgbsq.errors import ConfigError, MissingResourceError

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
SOURCE_KINDS = ("device", "video", "folder")


@runtime_checkable
class FrameSource(Protocol):
    """Something that gives RGB frames."""

    def read(self) -> np.ndarray | None:
        """The next frame, RGB uint8 (H, W, 3), or None when there is no more."""
        ...

    def close(self) -> None: ...


def _bgr_to_rgb(frame: np.ndarray) -> np.ndarray:
    if frame.ndim == 2:
        return np.ascontiguousarray(np.repeat(frame[..., None], 3, axis=2))
    if frame.shape[2] == 4:
        return cv2.cvtColor(frame, cv2.COLOR_BGRA2RGB)
    return cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)


class OpenCVDeviceSource:
    """A live camera through ``cv2.VideoCapture`` (device index or a device path).

    Capture drivers queue the frames the camera delivers (V4L2: a few buffers), so a caller
    that reads slower than the camera delivers (the node publishes at ``rate_hz``, e.g. 5 Hz,
    from a camera running at e.g. 30 fps) would get the oldest queued frame, several frames
    behind, and stamp it as new. A reader thread therefore reads the device continuously and
    keeps only the newest frame with the time it came out of the driver (:attr:`frame_time`).

    Args:
        device: index or path.
        width, height: requested capture size [px] (0: the device's default).
        capture: an opened ``cv2.VideoCapture``-like object to use instead (tests).
        clock: the time source of :attr:`frame_time` [s].
    """

    def __init__(
        self,
        device: int | str = 0,
        width: int = 0,
        height: int = 0,
        capture=None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.device = device
        self.cap = capture if capture is not None else cv2.VideoCapture(device)
        if not self.cap.isOpened():
            self.cap.release()
            raise MissingResourceError(
                f"cannot open camera device {device!r} with OpenCV; check that it exists "
                f"(ls /dev/video*) and is not busy, or use a video file or an image folder"
            )
        if width:
            self.cap.set(cv2.CAP_PROP_FRAME_WIDTH, width)
        if height:
            self.cap.set(cv2.CAP_PROP_FRAME_HEIGHT, height)
        self.clock = clock
        #: ``clock`` time at which the frame last returned by :meth:`read` left the driver
        self.frame_time: float | None = None
        self._newest: tuple[np.ndarray, float] | None = None
        self._changed = threading.Condition()
        self._stop = threading.Event()
        self._reader = threading.Thread(target=self._drain, name="camera-reader", daemon=True)
        self._reader.start()

    def _drain(self) -> None:
        while not self._stop.is_set():
            ok, frame = self.cap.read()
            if not ok:
                self._stop.wait(0.01)  # no frame (unplugged, not streaming yet): do not spin
                continue
            with self._changed:
                self._newest = (frame, self.clock())
                self._changed.notify_all()

    def read(self, timeout_s: float = 1.0) -> np.ndarray | None:
        """The newest frame not returned yet (waits up to ``timeout_s`` for one), or None."""
        with self._changed:
            if self._newest is None:
                self._changed.wait_for(lambda: self._newest is not None, timeout_s)
            if self._newest is None:
                return None
            (frame, self.frame_time), self._newest = self._newest, None
        return _bgr_to_rgb(frame)

    def close(self) -> None:
        self._stop.set()
        self._reader.join(timeout=2.0)
        self.cap.release()


class VideoFileSource:
    """Frames of a video file, optionally looping back to the start at its end."""

    def __init__(self, path: str | os.PathLike, loop: bool = True) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise MissingResourceError(f"video file {str(self.path)!r} does not exist")
        self.loop = loop
        self.cap = cv2.VideoCapture(str(self.path))
        ok, first = self.cap.read() if self.cap.isOpened() else (False, None)
        if not ok:
            self.cap.release()
            raise MissingResourceError(
                f"OpenCV cannot decode any frame of {str(self.path)!r} (unsupported codec?)"
            )
        self._pending: np.ndarray | None = first

    def read(self) -> np.ndarray | None:
        if self._pending is not None:
            frame, self._pending = self._pending, None
            return _bgr_to_rgb(frame)
        ok, frame = self.cap.read()
        if not ok and self.loop:
            self.cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
            ok, frame = self.cap.read()
        return _bgr_to_rgb(frame) if ok else None

    def close(self) -> None:
        self.cap.release()


class ImageFolderSource:
    """The images of a folder in name order, once or looping."""

    def __init__(self, path: str | os.PathLike, loop: bool = True) -> None:
        self.path = Path(path)
        if not self.path.is_dir():
            raise MissingResourceError(f"image folder {str(self.path)!r} does not exist")
        self.files = sorted(p for p in self.path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not self.files:
            raise MissingResourceError(
                f"image folder {str(self.path)!r} holds no image ({', '.join(IMAGE_SUFFIXES)})"
            )
        self.loop = loop
        self.index = 0

    def read(self) -> np.ndarray | None:
        if self.index >= len(self.files):
            if not self.loop:
                return None
            self.index = 0
        f = self.files[self.index]
        self.index += 1
        frame = cv2.imread(str(f), cv2.IMREAD_UNCHANGED)
        if frame is None:
            raise MissingResourceError(f"cannot decode image {str(f)!r}")
        if frame.dtype != np.uint8:
            raise ConfigError(f"image {str(f)!r} is {frame.dtype}; only 8-bit images are read")
        return _bgr_to_rgb(frame)

    def close(self) -> None:
        pass


def open_frame_source(kind: str, location: str, loop: bool = True) -> FrameSource:
    """Open a source by kind: 'device' (index or path), 'video' (file) or 'folder'."""
    if kind == "device":
        return OpenCVDeviceSource(int(location) if location.isdigit() else location)
    if kind == "video":
        return VideoFileSource(location, loop)
    if kind == "folder":
        return ImageFolderSource(location, loop)
    raise ConfigError(f"unknown frame source kind {kind!r}; allowed: {', '.join(SOURCE_KINDS)}")
