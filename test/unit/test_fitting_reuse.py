"""Fits handed back for unchanged views (rgbsq.fitting.reuse through SceneFitter)."""

import numpy as np
import pytest
import torch

from rgbsq.errors import ConfigError
from rgbsq.fitting import dataset_synth as ds
from rgbsq.fitting.pipeline import FitterConfig, SceneFitter
from rgbsq.fitting.reuse import FitMemory, ReuseConfig, ViewCells, agreement, overlap

torch.set_num_threads(1)
CAMERA = ds.look_at_pose(np.array([0.0, 0.0, 0.7]), np.zeros(3))
#: box half-sizes [m] and centres (x, y): A and B side by side 5 mm apart, C and D far off
BOXES = {
    "A": ((0.025, 0.03, 0.02), (-0.10, 0.00)),
    "B": ((0.025, 0.03, 0.02), (-0.045, 0.00)),
    "C": ((0.03, 0.02, 0.025), (0.10, 0.07)),
    "D": ((0.02, 0.035, 0.03), (0.10, -0.08)),
}


def _objects(moved: dict[str, tuple[float, float, float]] | None = None, drop=()):
    objs, names = [], []
    for name, (half, (x, y)) in BOXES.items():
        if name in drop:
            continue
        dx, dy, dz = (moved or {}).get(name, (0.0, 0.0, 0.0))
        T = np.eye(4)
        T[:3, 3] = (x + dx, y + dy, half[2] + dz)
        objs.append(ds.SceneObject(len(objs), np.array(half), np.array([0.2, 0.2]), T))
        names.append(name)
    return objs, names


def _view(moved=None, drop=(), noise=0.0, seed=0, camera=CAMERA):
    """[(instance id, world points, camera origin)] and the object names, in one order."""
    objs, names = _objects(moved, drop)
    clouds = ds.render_partial_clouds(objs, camera, 50)
    rng = np.random.default_rng(seed)
    inputs, order = [], []
    for k, cam_pts in sorted(clouds.items()):
        world = cam_pts @ camera[:3, :3].T + camera[:3, 3]
        world = world + rng.normal(scale=noise, size=world.shape) if noise else world
        inputs.append((10 * k + seed, world, camera[:3, 3].copy()))
        order.append(names[k])
    return inputs, order


def _fitter(tiny_models, **reuse):
    return SceneFitter(
        FitterConfig(
            method="full",
            checkpoint_dir=str(tiny_models),
            threads=1,
            refine_workers=1,
            reuse=ReuseConfig(**reuse),
        )
    )


def _reused(fits, order):
    return {name: fit.reused for name, fit in zip(order, fits, strict=True)}


def _params(sq):
    return np.concatenate([sq.scales, sq.shapes, sq.rotation.ravel(), sq.translation])


def test_an_unchanged_view_gets_the_same_fits_back(tiny_models):
    fitter = _fitter(tiny_models)
    inputs, _ = _view()
    first = fitter.fit_instances(inputs)
    assert not any(f.reused for f in first)
    again = fitter.fit_instances(inputs)
    assert all(f.reused for f in again)
    assert all("refine" not in f.timings_ms and "reuse_check" in f.timings_ms for f in again)
    for a, b in zip(first, again, strict=True):
        assert np.array_equal(_params(a.superquadric), _params(b.superquadric))
        assert b.quality == pytest.approx(a.quality)
    # nothing lost: a fitter without a memory fits that view to the same SQs
    fresh = SceneFitter(FitterConfig(checkpoint_dir=str(tiny_models), threads=1, refine_workers=1))
    for a, b in zip(fresh.fit_instances(inputs), again, strict=True):
        np.testing.assert_allclose(_params(a.superquadric), _params(b.superquadric), atol=1e-9)


def test_a_neighbour_taken_away_or_an_object_moved_is_refitted(tiny_models):
    fitter = _fitter(tiny_models)
    fitter.fit_instances(_view()[0])
    inputs, order = _view(drop=("B",))  # B picked: A, beside it, is seen anew
    assert _reused(fitter.fit_instances(inputs), order) == {"A": False, "C": True, "D": True}
    inputs, order = _view(drop=("B",), moved={"D": (0.01, 0.0, 0.0)})
    assert _reused(fitter.fit_instances(inputs), order) == {"A": True, "C": True, "D": False}
    inputs, order = _view(drop=("B",), moved={"D": (0.01, 0.0, 0.0), "C": (0.0, 0.0, 0.006)})
    assert _reused(fitter.fit_instances(inputs), order) == {"A": True, "C": False, "D": True}


def test_sensor_noise_alone_keeps_the_fits_and_a_new_viewpoint_drops_them(tiny_models):
    fitter = _fitter(tiny_models)
    fitter.fit_instances(_view(noise=0.001, seed=1)[0])
    inputs, order = _view(noise=0.001, seed=2)  # the same scene, noise drawn again
    assert all(_reused(fitter.fit_instances(inputs), order).values())
    moved_camera = ds.look_at_pose(np.array([0.01, 0.0, 0.7]), np.zeros(3))
    inputs, order = _view(noise=0.001, seed=3, camera=moved_camera)
    assert not any(_reused(fitter.fit_instances(inputs), order).values())


def test_a_fit_serves_at_most_max_reuses_requests(tiny_models):
    fitter = _fitter(tiny_models, max_reuses=2)
    inputs, _ = _view(drop=("A", "B"))
    flags = [all(f.reused for f in fitter.fit_instances(inputs)) for _ in range(5)]
    assert flags == [False, True, True, False, True]


def test_without_a_reuse_config_every_request_is_fitted(tiny_models):
    fitter = SceneFitter(
        FitterConfig(checkpoint_dir=str(tiny_models), threads=1, refine_workers=1)
    )
    inputs, _ = _view(drop=("A", "B"))
    fitter.fit_instances(inputs)
    assert not any(f.reused for f in fitter.fit_instances(inputs))


def test_overlap_and_agreement_allow_one_cell_of_jitter_only():
    box = np.zeros((20, 20), dtype=bool)
    box[5:15, 5:15] = True
    assert overlap(box, np.roll(box, 1, axis=1)) == 1.0  # an edge pixel's jitter
    assert overlap(box, np.roll(box, 3, axis=1)) == pytest.approx(0.8)  # a move
    assert overlap(box, np.zeros_like(box)) == 0.0
    depth = np.where(box, 0.70, np.nan)
    window = np.ones_like(box)
    assert agreement(depth, depth + 0.002, window, 0.003) == 1.0
    assert agreement(depth, depth + 0.004, window, 0.003) == 0.0
    gone = depth.copy()
    gone[5:10] = np.nan  # half of it taken away
    # the slack lets the row next to the lost half confirm it
    assert agreement(depth, gone, window, 0.003) == pytest.approx(110 / 150)
    assert agreement(depth, gone, np.zeros_like(box), 0.003) == 1.0  # nothing in the window


def test_view_cells_and_an_empty_memory():
    cfg = ReuseConfig()
    pts = np.array([[0.0, 0.0, 0.7], [0.05, 0.0, 0.7], [0.0, 0.05, 0.71]])
    cells = ViewCells(np.zeros(3), np.eye(3), cfg)
    idx, z = cells.project(np.vstack([pts, [[0.0, 0.0, -0.5]], [[np.nan, 0.0, 0.7]]]))
    assert len(np.unique(idx)) == 3  # the point behind the camera and the NaN are left out
    assert np.allclose(cells.depth_image([pts])[idx], z)
    memory = FitMemory(cfg)
    memory.begin([pts], np.zeros(3))
    assert memory.match(pts) is None  # nothing remembered yet
    with pytest.raises(ValueError, match="remember"):
        memory.remember([])


@pytest.mark.parametrize(
    "bad", [{"cell_rad": 0.0}, {"min_overlap": 1.5}, {"max_reuses": 0}, {"depth_tol_m": -1.0}]
)
def test_reuse_config_rejects_out_of_range_values(bad):
    with pytest.raises(ConfigError, match=next(iter(bad))):
        ReuseConfig(**bad)
