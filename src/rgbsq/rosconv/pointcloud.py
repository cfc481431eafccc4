"""sensor_msgs/PointCloud2 <-> (N, 3) float32 arrays, without sensor_msgs_py (not on PyPI)."""

from __future__ import annotations

import numpy as np
from sensor_msgs.msg import PointCloud2, PointField

from rgbsq.errors import InvalidInputError

_XYZ_FIELDS = [
    PointField(name="x", offset=0, datatype=PointField.FLOAT32, count=1),
    PointField(name="y", offset=4, datatype=PointField.FLOAT32, count=1),
    PointField(name="z", offset=8, datatype=PointField.FLOAT32, count=1),
]
_NUMPY_OF_FIELD = {
    PointField.INT8: np.int8,
    PointField.UINT8: np.uint8,
    PointField.INT16: np.int16,
    PointField.UINT16: np.uint16,
    PointField.INT32: np.int32,
    PointField.UINT32: np.uint32,
    PointField.FLOAT32: np.float32,
    PointField.FLOAT64: np.float64,
}


def xyz_to_pointcloud2(points: np.ndarray, header=None) -> PointCloud2:
    """Unordered cloud (height 1) of points (N, 3) [m] with float32 x, y, z fields."""
    points = np.asarray(points)
    if points.ndim != 2 or points.shape[1] != 3:
        raise InvalidInputError(f"expected points (N, 3), got {points.shape}")
    data = np.ascontiguousarray(points, dtype=np.float32)
    msg = PointCloud2()
    if header is not None:
        msg.header = header
    msg.height = 1
    msg.width = int(data.shape[0])
    msg.fields = list(_XYZ_FIELDS)
    msg.is_bigendian = False
    msg.point_step = 12
    msg.row_step = 12 * msg.width
    msg.is_dense = bool(np.all(np.isfinite(data)))
    msg.data = data.tobytes()
    return msg


def pointcloud2_to_xyz(msg: PointCloud2) -> np.ndarray:
    """Points (N, 3) float32 of a PointCloud2 with x, y, z fields (organised clouds flatten)."""
    names = {f.name: f for f in msg.fields}
    if not {"x", "y", "z"} <= names.keys():
        raise InvalidInputError(f"PointCloud2 lacks x/y/z fields (has {sorted(names)})")
    endian = ">" if msg.is_bigendian else "<"
    dtype = np.dtype(
        {
            "names": ["x", "y", "z"],
            "formats": [
                np.dtype(_NUMPY_OF_FIELD[names[c].datatype]).newbyteorder(endian) for c in "xyz"
            ],
            "offsets": [names[c].offset for c in "xyz"],
            "itemsize": msg.point_step,
        }
    )
    count = msg.width * msg.height
    if count == 0:
        return np.zeros((0, 3), dtype=np.float32)
    raw = np.frombuffer(msg.data, dtype=np.uint8)  # bytes or array('B'): no copy
    if len(raw) < msg.row_step * msg.height or msg.row_step < msg.point_step * msg.width:
        raise InvalidInputError(
            f"PointCloud2 buffer too small: {len(raw)} bytes for {msg.height}x{msg.width} points"
        )
    rows = raw[: msg.row_step * msg.height]
    rows = rows.reshape(msg.height, msg.row_step)[:, : msg.point_step * msg.width]
    structured = np.ascontiguousarray(rows).reshape(-1).view(dtype)
    return np.stack([structured[c].astype(np.float32) for c in "xyz"], axis=1)


def finite_xyz_or_empty(msg: PointCloud2) -> np.ndarray:
    """Finite points (N, 3) float64 of a PointCloud2; (0, 3) for an empty one, also one
    without fields (an optional cloud a sender left unfilled, e.g. a detection with no
    unsegmented content)."""
    if msg.width * msg.height == 0:
        return np.zeros((0, 3))
    points = pointcloud2_to_xyz(msg).astype(float)
    return points[np.all(np.isfinite(points), axis=1)]
