"""Scene fitting pipeline (rgbsq.fitting.pipeline): per-instance errors, frames, methods."""

import numpy as np
import pytest
import torch

from rgbsq.errors import ConfigError, MissingResourceError
from rgbsq.fitting import dataset_synth as ds
from rgbsq.fitting.pipeline import FitterConfig, SceneFitter, view_frame
from rgbsq.metrics import mte_mm, sq_errors
from rgbsq.sq import Superquadric

torch.set_num_threads(1)


def _scene():
    rng = np.random.default_rng(3)
    cat = ds.make_catalogue(4, seed=2)
    objs = ds.random_scene(rng, cat, np.arange(4), 2)
    T_wc = ds.view_poses(rng, 1)[0]
    clouds = ds.render_partial_clouds(objs, T_wc, 60)
    T_cw = np.linalg.inv(T_wc)
    gts = {k: (T_cw @ objs[k].T_world_sq) for k in clouds}
    return objs, clouds, gts, T_wc


def test_bad_clouds_reported_per_instance_others_fitted(tiny_models):
    _, clouds, _, _ = _scene()
    good = next(iter(clouds.values()))
    nan_cloud = good.copy()
    nan_cloud[:] = np.nan
    inst = [
        (1, good, None),
        (2, np.zeros((5, 3)), None),
        (3, np.zeros((10, 2)), None),
        (4, nan_cloud, None),
        (5, good * 50.0, None),
    ]
    fitter = SceneFitter(FitterConfig(method="no_post", checkpoint_dir=str(tiny_models)))
    out = fitter.fit_instances(inst)
    assert [o.instance_id for o in out] == [1, 2, 3, 4, 5]
    assert out[0].error is None and isinstance(out[0].superquadric, Superquadric)
    assert 0.0 <= out[0].quality <= 1.0 and out[0].n_points == len(good)
    assert "network" in out[0].timings_ms
    assert out[1].error.startswith("too_few_points") and out[1].superquadric is None
    assert out[2].error.startswith("bad_shape")
    assert out[3].error.startswith("too_few_points") or out[3].error.startswith("empty")
    assert out[4].error.startswith("too_large")


def test_full_pipeline_recovers_centre_in_world_frame(tiny_models):
    # post-processing pulls even an untrained network's SQ onto the cloud; world-frame input
    objs, clouds, _, T_wc = _scene()
    fitter = SceneFitter(FitterConfig(method="full", checkpoint_dir=str(tiny_models)))
    inst = [(k, pts @ T_wc[:3, :3].T + T_wc[:3, 3], T_wc[:3, 3]) for k, pts in clouds.items()]
    out = fitter.fit_instances(inst)
    for o in out:
        assert o.error is None, o.error
        gt = Superquadric(
            scales=objs[o.instance_id].scales,
            shapes=objs[o.instance_id].shapes,
            rotation=objs[o.instance_id].T_world_sq[:3, :3],
            translation=objs[o.instance_id].T_world_sq[:3, 3],
        )
        size_mm = 1e3 * gt.scales.max()
        assert mte_mm(o.superquadric, gt) < 0.5 * size_mm
        assert {"preprocess", "network", "icp", "refine"} <= set(o.timings_ms)


def test_scored_sqs_get_their_data_cost_beside_the_fits(tiny_models):
    _, clouds, _, _ = _scene()
    cfg = FitterConfig(method="full", checkpoint_dir=str(tiny_models))
    inst = [(k, pts, None) for k, pts in clouds.items()]
    fits = SceneFitter(cfg).fit_instances(inst)
    assert all(f.data_costs is None for f in fits)  # nothing asked
    # each fit scored against itself, by a fresh fitter (the same fits, none reused): both
    # costs agree, so the scored SQ reached the fit's frame; a copy 2 cm off costs more
    first, other = fits[0], fits[1]
    again = SceneFitter(cfg).fit_instances(inst, score={other.instance_id: other.superquadric})
    assert again[0].data_costs is None and "score" not in again[0].timings_ms  # not asked
    c_other = again[1].data_costs
    assert c_other is not None and c_other[1] == pytest.approx(c_other[0], rel=1e-6)
    assert "score" in again[1].timings_ms
    moved = first.superquadric.replace(
        translation=first.superquadric.translation + np.array([0.02, 0.0, 0.0])
    )
    c_first = SceneFitter(cfg).fit_instances(inst, score={first.instance_id: moved})[0].data_costs
    assert c_first is not None and c_first[1] > 1.5 * c_first[0]


def test_methods_and_missing_checkpoint(tiny_models, tmp_path):
    with pytest.raises(ConfigError):
        FitterConfig(method="bogus")
    with pytest.raises(MissingResourceError):
        SceneFitter(FitterConfig(method="full", checkpoint_dir=str(tmp_path)))
    _, clouds, _, _ = _scene()
    k, pts = next(iter(clouds.items()))
    for method in ("no_pre", "no_global", "no_local"):
        out = SceneFitter(
            FitterConfig(method=method, checkpoint_dir=str(tiny_models), refine_nfev=3)
        ).fit_instances([(k, pts, None)])
        assert out[0].error is None, (method, out[0].error)


def test_view_frame_points_z_at_cloud():
    pts = np.random.default_rng(0).normal(size=(100, 3)) * 0.01 + [0.3, -0.2, 0.1]
    vp = np.array([0.0, 0.0, 0.8])
    T = view_frame(pts, vp)
    assert np.allclose(T[:3, :3].T @ T[:3, :3], np.eye(3)) and np.isclose(
        np.linalg.det(T[:3, :3]), 1
    )
    local = (pts - vp) @ T[:3, :3]
    c = local.mean(0)
    assert np.allclose(c[:2], 0, atol=1e-9) and c[2] > 0


def test_dense_clouds_are_thinned_before_the_plane_fit_and_outlier_removal(
    tiny_models, monkeypatch
):
    from rgbsq.fitting import preprocess

    _, clouds, _, _ = _scene()
    k, pts = max(clouds.items(), key=lambda kv: len(kv[1]))
    assert len(pts) > 1500
    seen: list[int] = []
    plane_fit = preprocess.remove_support_plane

    def recording(points, *args, **kwargs):
        seen.append(len(points))
        return plane_fit(points, *args, **kwargs)

    monkeypatch.setattr(preprocess, "remove_support_plane", recording)
    for cap in (1024, 0):
        cfg = FitterConfig(method="no_post", checkpoint_dir=str(tiny_models), max_raw_points=cap)
        out = SceneFitter(cfg).fit_instances([(k, pts, None)])
        assert out[0].error is None and out[0].n_points == len(pts)  # the raw count is reported
    assert seen == [1024, len(pts)]
    for bad in (-1, 100):
        with pytest.raises(ConfigError, match="max_raw_points"):
            FitterConfig(max_raw_points=bad)


def test_refining_instances_on_two_threads_gives_the_sequential_fits(tiny_models):
    _, clouds, _, _ = _scene()
    bad = np.full((10, 3), np.nan)  # a bad cloud in the middle keeps its place and its error
    inst = [(k, p, None) for k, p in clouds.items()]
    inst.insert(1, (99, bad, None))
    fits = {}
    for workers in (1, 2):
        cfg = FitterConfig(method="full", checkpoint_dir=str(tiny_models), refine_workers=workers)
        fits[workers] = SceneFitter(cfg).fit_instances(inst)
    assert len(clouds) >= 2
    for one, two in zip(fits[1], fits[2], strict=True):
        assert one.instance_id == two.instance_id and one.error == two.error
        if one.superquadric is None:
            assert two.superquadric is None
            continue
        # the same arithmetic; only memory alignment (SIMD rounding, ~1e-12) may differ
        assert one.superquadric.allclose(two.superquadric, atol=1e-7)
        assert one.quality == pytest.approx(two.quality, abs=1e-7)
    assert [f.instance_id for f in fits[2]] == [i for i, _, _ in inst]
    for bad_workers in (0, 1.5):
        with pytest.raises(ConfigError, match="refine_workers"):
            FitterConfig(refine_workers=bad_workers)


def test_refine_workers_run_instances_side_by_side_with_blas_on_one_thread(tiny_models):
    import threading

    from threadpoolctl import threadpool_info

    cfg = FitterConfig(method="no_post", checkpoint_dir=str(tiny_models), refine_workers=2)
    barrier = threading.Barrier(2, timeout=10.0)  # one after the other, it would break
    blas_threads = []

    def work(k: int) -> None:
        barrier.wait()
        blas_threads.extend(i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas")

    SceneFitter(cfg)._for_each(work, 2)
    assert blas_threads and set(blas_threads) == {1}
    order: list[int] = []
    SceneFitter(
        FitterConfig(method="no_post", checkpoint_dir=str(tiny_models), refine_workers=1)
    )._for_each(order.append, 3)
    assert order == [0, 1, 2]


def _turn_z(deg: float) -> np.ndarray:
    a = np.radians(deg)
    return np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])


def test_second_look_turns_the_cloud_about_the_ray_and_its_guess_back(tiny_models):
    # a stand-in network: far off on the cloud as seen, exact on the cloud turned by 60° about
    # the viewing ray (in that turned frame). Only a second look turned back by the same angle
    # (60° is no symmetry of the SQ, nor a turn among the hypotheses) starts the refinement at
    # the true SQ; one LM step each keeps the fits near their starts.
    objs, clouds, gts, _ = _scene()
    k = max(clouds, key=lambda i: len(clouds[i]))
    pts = clouds[k]
    gt = Superquadric(
        scales=objs[k].scales,
        shapes=objs[k].shapes,
        rotation=gts[k][:3, :3],
        translation=gts[k][:3, 3],
    )
    T_fv = view_frame(pts, np.zeros(3))  # the pipeline's view frame of this cloud
    gt_view = gt.transformed(np.linalg.inv(T_fv))
    R = _turn_z(60.0)
    calls: list[int] = []

    def network(batch: list[np.ndarray]) -> list[Superquadric]:
        calls.append(len(batch))
        far = Superquadric(
            scales=[0.01, 0.01, 0.01],
            shapes=[1.0, 1.0],
            rotation=np.eye(3),
            translation=batch[0].mean(axis=0) + np.array([0.08, 0.0, 0.0]),
        )
        turned = gt_view.replace(
            rotation=R @ gt_view.rotation, translation=R @ gt_view.translation
        )
        return [far] + [turned] * (len(batch) - 1)

    err = {}
    for deg in (0.0, 60.0):
        cfg = FitterConfig(
            method="full",
            checkpoint_dir=str(tiny_models),
            second_look_deg=deg,
            pca_starts=False,
            screen_iterations=1,
            polish_iterations=1,
        )
        fitter = SceneFitter(cfg)
        fitter._network = network
        (fit,) = fitter.fit_instances([(k, pts, None)])
        assert fit.error is None, fit.error
        e = sq_errors(fit.superquadric, gt)
        err[deg] = (e.mte_mm, e.mre_deg)
    assert calls == [1, 2]  # one batch, the second looks after the first
    assert err[60.0][0] < 2.0 and err[60.0][1] < 3.0, err
    assert err[0.0][0] > 10.0, err
    for bad in (-1.0, 360.0, float("nan")):
        with pytest.raises(ConfigError, match="second_look_deg"):
            FitterConfig(second_look_deg=bad)


def _sink_below(sq: Superquadric, floor: np.ndarray) -> float:
    return float(max(0.0, -(sq.sample_surface(3000) @ floor[:3] + floor[3]).min()))


def test_the_floor_is_used_in_every_instance_frame_and_a_bad_plane_is_refused(tiny_models):
    from rgbsq.errors import InvalidInputError
    from rgbsq.fitting.dataset_sources import floor_in_camera

    # the plane is put 1 cm above the floor the objects stand on: their hidden bottoms
    # reach through it unless the fit is kept out, in whichever frame the clouds come
    _objs, clouds, _, T_wc = _scene()
    fitter = SceneFitter(FitterConfig(method="full", checkpoint_dir=str(tiny_models)))
    floor_cam = floor_in_camera(T_wc, 0.01)
    cam = [(k, pts, None) for k, pts in clouds.items()]
    world = [(k, pts @ T_wc[:3, :3].T + T_wc[:3, 3], T_wc[:3, 3]) for k, pts in clouds.items()]
    free = fitter.fit_instances(cam)
    held = fitter.fit_instances(cam, floor=floor_cam)
    held_w = fitter.fit_instances(world, floor=[0.0, 0.0, 1.0, -0.01])
    for f, h, hw in zip(free, held, held_w, strict=True):
        sunk = _sink_below(f.superquadric, floor_cam)
        assert sunk > 0.006  # what it would have been
        # a soft term (2 mm free): it trades a few mm against the cloud's own terms (5.3 mm
        # left of 8.9 on one of these with outlier_std_ratio 5, whose clouds keep more of the
        # sides; 4.2 of 9.1 with 2)
        assert _sink_below(h.superquadric, floor_cam) < min(0.006, 0.6 * sunk)
        back = hw.superquadric.transformed(np.linalg.inv(T_wc))
        assert sq_errors(back, h.superquadric).mte_mm < 0.5
    off = SceneFitter(
        FitterConfig(method="full", checkpoint_dir=str(tiny_models), floor_weight=0.0)
    )
    for f, o in zip(free, off.fit_instances(cam, floor=floor_cam), strict=True):
        assert o.superquadric.allclose(f.superquadric)
    with pytest.raises(InvalidInputError, match="floor plane"):
        fitter.fit_instances(cam, floor=[0.0, 0.0, 0.0, 1.0])
    with pytest.raises(ConfigError, match="floor_weight"):
        FitterConfig(floor_weight=-1.0)
