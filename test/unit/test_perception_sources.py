"""Frame sources of the camera node: folder, video file, device; errors at construction."""

import time

import cv2
import numpy as np
import pytest

from rgbsq.errors import ConfigError, MissingResourceError
from rgbsq.perception.camera_stream import CameraStream
from rgbsq.perception.sources import (
    ImageFolderSource,
    OpenCVDeviceSource,
    VideoFileSource,
    open_frame_source,
)


def _frames(rng, n=3):
    return [rng.integers(0, 255, (24, 32, 3), dtype=np.uint8) for _ in range(n)]


def test_folder_once_and_looping(tmp_path, rng):
    frames = _frames(rng)
    for i, f in enumerate(frames):
        cv2.imwrite(str(tmp_path / f"{i:03d}.png"), f[:, :, ::-1])
    (tmp_path / "notes.txt").write_text("not an image")
    once = ImageFolderSource(tmp_path, loop=False)
    got = [once.read() for _ in range(4)]
    for a, b in zip(got[:3], frames, strict=True):
        np.testing.assert_array_equal(a, b)  # RGB order, lossless
    assert got[3] is None
    loop = open_frame_source("folder", str(tmp_path), loop=True)
    seq = [loop.read() for _ in range(5)]
    np.testing.assert_array_equal(seq[3], frames[0])


def test_video_file_loops(tmp_path, rng):
    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, (32, 24))
    assert writer.isOpened()
    for f in _frames(rng, 4):
        writer.write(f[:, :, ::-1])
    writer.release()
    src = VideoFileSource(path, loop=True)
    frames = [src.read() for _ in range(6)]
    assert all(f is not None and f.shape == (24, 32, 3) and f.dtype == np.uint8 for f in frames)
    once = VideoFileSource(path, loop=False)
    n = 0
    while once.read() is not None:
        n += 1
        assert n < 100
    assert n == 4


def test_missing_sources_fail_at_construction(tmp_path):
    with pytest.raises(MissingResourceError, match="does not exist"):
        VideoFileSource(tmp_path / "nope.mp4")
    with pytest.raises(MissingResourceError, match="does not exist"):
        ImageFolderSource(tmp_path / "nope")
    with pytest.raises(MissingResourceError, match="no image"):
        ImageFolderSource(tmp_path)
    (tmp_path / "bad.avi").write_bytes(b"garbage")
    with pytest.raises(MissingResourceError, match="cannot decode"):
        VideoFileSource(tmp_path / "bad.avi")
    with pytest.raises(MissingResourceError, match="camera device"):
        OpenCVDeviceSource(str(tmp_path / "video99"))
    with pytest.raises(ConfigError, match="allowed: device"):
        open_frame_source("webcam", "0")


class _QueuedCamera:
    """A fake capture device: a camera delivering a frame every ``period_s`` into a driver
    queue of ``buffers`` frames (new frames dropped while it is full, as V4L2 does); ``read``
    dequeues the oldest, or waits for the next. Each frame's pixels hold its index."""

    def __init__(self, period_s: float = 0.05, buffers: int = 4):
        self.period_s, self.buffers = period_s, buffers
        self.t0 = time.monotonic()
        self.queue: list[int] = []
        self.delivered = 0  # frames the camera has made so far (queued or dropped)

    def newest_made(self) -> int:
        return int((time.monotonic() - self.t0) / self.period_s)

    def _deliver(self) -> None:
        for k in range(self.delivered, self.newest_made() + 1):
            if len(self.queue) < self.buffers:
                self.queue.append(k)
        self.delivered = max(self.delivered, self.newest_made() + 1)

    def read(self):
        self._deliver()
        while not self.queue:
            time.sleep(0.002)
            self._deliver()
        k = self.queue.pop(0)
        return True, np.full((4, 6, 3), k % 256, np.uint8)

    def isOpened(self):
        return True

    def set(self, *_):
        return True

    def release(self):
        pass


def test_device_source_hands_out_the_newest_frame_not_the_oldest_queued():
    """Read at 5 Hz from a 20 fps camera with a 4-frame driver queue: reading the device on
    demand gives frames 3-4 behind (0.15-0.2 s old, stamped as new); the draining reader
    gives the newest frame and the time it came out."""
    fake = _QueuedCamera(period_s=0.05, buffers=4)
    source = OpenCVDeviceSource(capture=fake)
    stream = CameraStream(source, 6, 4, "error", finite=False)
    try:
        lags = []
        for _ in range(5):
            time.sleep(0.2)
            frame = stream.read()
            newest = fake.newest_made()
            lags.append(newest - int(frame[0, 0, 0]))
            assert 0.0 <= stream.frame_age_s() < 0.2
        assert max(lags) <= 1, lags  # one period of slack for a busy machine
    finally:
        source.close()
    # the same camera read on demand, as before the reader thread
    direct = _QueuedCamera(period_s=0.05, buffers=4)
    direct_lags = []
    for _ in range(5):
        time.sleep(0.2)
        _, frame = direct.read()
        direct_lags.append(direct.newest_made() - int(frame[0, 0, 0]))
    assert min(direct_lags[1:]) >= 2, direct_lags
