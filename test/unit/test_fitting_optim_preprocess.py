"""Tests of rgbsq.fitting.preprocess: validation errors, outlier/plane removal, FPS."""

from __future__ import annotations

import numpy as np
import pytest

from rgbsq.errors import InvalidInputError
from rgbsq.fitting.preprocess import (
    BadCloudError,
    farthest_point_sample,
    preprocess_cloud,
    remove_outliers,
    remove_support_plane,
    validate_cloud,
)
from rgbsq.sq import Superquadric


def _object(n=3000, seed=0) -> np.ndarray:
    sq = Superquadric([0.04, 0.03, 0.02], [0.5, 0.5], np.eye(3), [0.0, 0.0, 0.6])
    p = sq.sample_surface(n)
    return p + np.random.default_rng(seed).normal(0, 0.0005, p.shape)


@pytest.mark.parametrize(
    ("cloud", "reason"),
    [
        (np.zeros((0, 3)), "empty"),
        (np.zeros((10, 3)), "too_few_points"),
        (np.zeros((100, 2)), "bad_shape"),
        (np.vstack([np.zeros((99, 3)), [[np.nan, 0, 0]]]), "non_finite"),
        (np.vstack([np.zeros((99, 3)), [[2.0, 0, 0]]]), "too_large"),
    ],
)
def test_bad_clouds_raise_with_reason(cloud, reason) -> None:
    with pytest.raises(BadCloudError) as info:
        validate_cloud(cloud)
    assert info.value.reason == reason
    assert isinstance(info.value, InvalidInputError)


def test_nan_rows_dropped_in_pipeline_and_too_few_after_filter() -> None:
    p = _object()
    p[:100] = np.nan
    res = preprocess_cloud(p)
    assert res.points.shape == (2000, 3) and res.n_valid == len(p) - 100
    few = _object()[:60]
    few[:20] = np.nan
    with pytest.raises(BadCloudError) as info:
        preprocess_cloud(few)
    assert info.value.reason == "too_few_points"


def test_outliers_and_stray_cluster_removed() -> None:
    rng = np.random.default_rng(1)
    obj = _object()
    stray = rng.uniform(-0.15, 0.15, size=(60, 3)) + np.array([0.0, 0.0, 0.6])
    blob = rng.normal(0, 0.002, size=(80, 3)) + np.array([0.2, 0.2, 0.6])
    kept = remove_outliers(np.vstack([obj, stray, blob]))
    assert np.all(np.linalg.norm(kept - [0.2, 0.2, 0.6], axis=1) > 0.05)
    assert len(kept) > 0.95 * len(obj)
    far = np.abs(kept - [0, 0, 0.6]).max(axis=1) > 0.06
    assert far.sum() < 10


def test_support_plane_removed_but_top_face_kept() -> None:
    rng = np.random.default_rng(2)
    obj = _object()  # z is the viewing direction; "up" is -z (towards the camera)
    floor = np.column_stack([rng.uniform(-0.1, 0.1, (1500, 2)), np.full(1500, 0.6 + 0.021)])
    kept = remove_support_plane(np.vstack([obj, floor]), up=[0, 0, -1.0], distance=0.002)
    assert len(kept) < len(obj) + 100
    # a box-like object alone: its flat top face must not be removed
    box = Superquadric([0.04, 0.03, 0.02], [0.1, 0.1], np.eye(3), [0.0, 0.0, 0.6]).sample_surface(
        3000
    )
    visible = box[box[:, 2] < 0.6]
    assert len(remove_support_plane(visible, up=[0, 0, -1.0])) == len(visible)


def test_a_plane_holding_almost_the_whole_cloud_is_the_object_s_own_face() -> None:
    """An upright U-channel seen from above: its inner floor (48 x 30 mm) and 5 % of points on
    its walls above it. The floor is not a residue under the object and stays (without the cap,
    max_fraction = 1, it went and left the walls' 50 points); a floor under an object holding
    12 % of the cloud is a residue and still goes."""
    rng = np.random.default_rng(3)
    floor = np.column_stack(
        [
            rng.uniform(-0.024, 0.024, (950, 1)),
            rng.uniform(-0.015, 0.015, (950, 1)),
            np.full((950, 1), 0.6),
        ]
    )
    walls = np.column_stack(
        [
            rng.choice([-0.024, 0.024], (50, 1)),
            rng.uniform(-0.015, 0.015, (50, 1)),
            rng.uniform(0.585, 0.595, (50, 1)),
        ]
    )
    channel = np.vstack([floor, walls])
    assert len(remove_support_plane(channel, up=[0, 0, -1.0], distance=0.002)) == len(channel)
    assert len(remove_support_plane(channel, up=[0, 0, -1.0], max_fraction=1.0)) == len(walls)
    residue = np.vstack([_object(), floor[:400] + np.array([0.0, 0.0, 0.021])])
    assert len(remove_support_plane(residue, up=[0, 0, -1.0], distance=0.002)) < 3100


def test_fps_exact_count_and_padding() -> None:
    p = _object(5000)
    out = farthest_point_sample(p, 2000)
    assert out.shape == (2000, 3)
    few = p[:700]
    padded = farthest_point_sample(few, 2000)
    assert padded.shape == (2000, 3) and len(np.unique(padded, axis=0)) == 700
