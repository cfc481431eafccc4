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


def _oblique_box_cloud(n_flying: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A 8 x 6 x 6 cm box on the floor seen from 0.6 m up and 0.25 m aside, 1 mm noise (camera
    frame): all points, mask of those on its two side faces (seen at grazing angles), the
    flying pixels added behind its silhouette, and the up direction."""
    from rgbsq.fitting import dataset_synth as ds

    T_world_camera = ds.look_at_pose(np.array([0.25, 0.0, 0.6]), np.zeros(3))
    T = np.eye(4)
    T[:3, 3] = (0.0, 0.0, 0.03)
    box = ds.SceneObject(0, np.array([0.04, 0.03, 0.03]), np.array([0.1, 0.1]), T)
    cam = ds.render_partial_clouds([box], T_world_camera, 50)[0]
    rng = np.random.default_rng(0)
    cam = cam + rng.normal(size=cam.shape) * 0.001
    world_z = cam @ T_world_camera[2, :3] + T_world_camera[2, 3]
    sides = np.abs(world_z - 0.06) > 0.003  # not on the top face
    uv = cam[:, :2] / cam[:, 2:]
    rim = cam[np.argsort(np.linalg.norm(uv - uv.mean(axis=0), axis=1))[-n_flying:]]
    # ToF-like mixed pixels: between the rim and the background, on the rim's camera rays
    flying = rim * (1.0 + rng.uniform(0.02, 0.1, size=(n_flying, 1))) if n_flying else rim[:0]
    return cam, sides, flying, T_world_camera[:3, :3].T @ np.array([0.0, 0.0, 1.0])


def _kept(ratio: float, cloud: np.ndarray, up: np.ndarray, probe: np.ndarray) -> np.ndarray:
    """Which ``probe`` points the fitter's pre-processing keeps (every point: no thinning, and
    the refinement's FPS asks for more points than there are)."""
    from scipy.spatial import cKDTree

    from rgbsq.fitting.pipeline import FitterConfig, SceneFitter

    cfg = FitterConfig(outlier_std_ratio=ratio, max_raw_points=0, refine_points=50_000)
    _, dense = SceneFitter(cfg)._prepare(cloud, up)
    return cKDTree(dense).query(probe)[0] < 1e-9


def test_the_outlier_removal_keeps_faces_seen_at_grazing_angles() -> None:
    from rgbsq.fitting.pipeline import FitterConfig

    cloud, sides, _, up = _oblique_box_cloud()
    default = FitterConfig().outlier_std_ratio
    assert np.mean(_kept(default, cloud, up, cloud[sides])) > 0.95
    # a ratio of 2 drops about a fifth of these faces: sparser, so farther from their neighbours
    assert np.mean(_kept(2.0, cloud, up, cloud[sides])) < 0.9


def test_the_outlier_removal_drops_flying_pixels() -> None:
    from rgbsq.fitting.pipeline import FitterConfig

    cloud, _, flying, up = _oblique_box_cloud(n_flying=40)
    both = np.vstack([cloud, flying])
    assert np.mean(_kept(FitterConfig().outlier_std_ratio, both, up, flying)) <= 0.1
    assert np.mean(_kept(100.0, both, up, flying)) > 0.8  # no removal keeps them


def test_an_outlier_ratio_out_of_range_is_refused() -> None:
    from rgbsq.errors import ConfigError
    from rgbsq.fitting.pipeline import FitterConfig

    for bad in (0.0, 0.4, 101.0, float("nan")):
        with pytest.raises(ConfigError, match="outlier_std_ratio"):
            FitterConfig(outlier_std_ratio=bad)
