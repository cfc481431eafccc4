"""sq_fitting_node in-process: its parameters reach the fitter, out-of-range values are refused."""

from __future__ import annotations

import pytest

pytest.importorskip("rgbsq_msgs", reason="needs the ROS workspace (make test)")

from rclpy.parameter import Parameter


@pytest.fixture
def fitting_node(ros_context):
    from rgbsq_fitting.sq_fitting_node import SqFittingNode

    node = SqFittingNode(
        context=ros_context, parameter_overrides=[Parameter("subscribe_clouds", value=False)]
    )
    yield node
    node.destroy_node()


def test_refine_workers_reaches_the_fitter_and_out_of_range_values_are_refused(fitting_node):
    assert fitting_node._fitter("full").config.refine_workers == 2  # the declared default
    for bad in (0, 17):
        (result,) = fitting_node.set_parameters([Parameter("refine_workers", value=bad)])
        assert not result.successful and "refine_workers" in result.reason
    assert fitting_node.get_parameter("refine_workers").value == 2
    (result,) = fitting_node.set_parameters([Parameter("refine_workers", value=1)])
    assert result.successful
    assert fitting_node._fitter("full").config.refine_workers == 1  # rebuilt with it


def test_a_refused_value_keeps_the_loaded_fitter(fitting_node):
    loaded = fitting_node._fitter("full")
    (result,) = fitting_node.set_parameters([Parameter("min_points", value=0)])
    assert not result.successful
    assert fitting_node._fitter("full") is loaded


def test_second_look_reaches_the_fitter_and_out_of_range_values_are_refused(fitting_node):
    assert fitting_node._fitter("full").config.second_look_deg == 0.0  # the declared default
    for bad in (-1.0, 360.0):
        (result,) = fitting_node.set_parameters([Parameter("second_look_deg", value=bad)])
        assert not result.successful
    (result,) = fitting_node.set_parameters([Parameter("second_look_deg", value=90.0)])
    assert result.successful
    assert fitting_node._fitter("full").config.second_look_deg == 90.0  # rebuilt with it


def test_the_floor_weight_reaches_the_fitter_and_the_floor_is_the_source_bin(fitting_node):
    from rgbsq.sim.config import CellConfig

    assert fitting_node._fitter("full").config.floor_weight == 0.0  # the declared default
    floor_z = float(CellConfig().source_bin.T_world_bin[2, 3])
    assert list(fitting_node._floor_world) == [0.0, 0.0, 1.0, -floor_z]
    for bad in (-0.5, 101.0):
        (result,) = fitting_node.set_parameters([Parameter("floor_weight", value=bad)])
        assert not result.successful
    (result,) = fitting_node.set_parameters([Parameter("floor_weight", value=2.0)])
    assert result.successful
    assert fitting_node._fitter("full").config.floor_weight == 2.0  # rebuilt with it


def test_the_outlier_std_ratio_reaches_the_fitter_and_is_range_checked(fitting_node):
    from rgbsq.fitting.pipeline import MONOCULAR_OUTLIER_STD_RATIO, FitterConfig

    # the declared default is the camera's, not the one eval fit's clean clouds use
    default = MONOCULAR_OUTLIER_STD_RATIO
    assert default != FitterConfig().outlier_std_ratio
    assert fitting_node._fitter("full").config.outlier_std_ratio == default
    for bad in (0.0, 0.4, 101.0):
        (result,) = fitting_node.set_parameters([Parameter("outlier_std_ratio", value=bad)])
        assert not result.successful
    assert fitting_node._fitter("full").config.outlier_std_ratio == default  # nothing lost
    (result,) = fitting_node.set_parameters([Parameter("outlier_std_ratio", value=7.5)])
    assert result.successful
    assert fitting_node._fitter("full").config.outlier_std_ratio == 7.5  # rebuilt with it


def test_the_cell_parameters_keep_the_cameras_outlier_removal():
    from pathlib import Path

    import yaml

    from rgbsq.fitting.pipeline import MONOCULAR_OUTLIER_STD_RATIO

    path = Path(__file__).resolve().parents[2] / "params" / "sq_fitting_node.yaml"
    params = yaml.safe_load(path.read_text())["sq_fitting_node"]["ros__parameters"]
    assert params["outlier_std_ratio"] == MONOCULAR_OUTLIER_STD_RATIO


def _clouds_msg(drop=()):
    """An InstanceCloudArray of three boxes seen from 0.7 m (camera-frame clouds)."""
    import numpy as np
    from geometry_msgs.msg import TransformStamped

    from rgbsq.fitting import dataset_synth as ds
    from rgbsq.geometry.transforms import quat_xyzw_from_matrix
    from rgbsq.rosconv import xyz_to_pointcloud2
    from rgbsq_msgs.msg import InstanceCloud, InstanceCloudArray

    T_world_camera = ds.look_at_pose(np.array([0.0, 0.0, 0.7]), np.zeros(3))
    boxes = {"A": (-0.1, 0.0), "B": (-0.045, 0.0), "C": (0.1, 0.06)}  # A, B 5 mm apart
    objs = []
    for name, (x, y) in boxes.items():
        if name not in drop:
            T = np.eye(4)
            T[:3, 3] = (x, y, 0.02)
            half = np.array([0.025, 0.03, 0.02])
            objs.append(ds.SceneObject(len(objs), half, np.array([0.2, 0.2]), T))
    msg = InstanceCloudArray()
    msg.header.frame_id = "camera_optical_frame"
    msg.world_from_camera = TransformStamped()
    msg.world_from_camera.header.frame_id = "world"
    t, q = msg.world_from_camera.transform.translation, msg.world_from_camera.transform.rotation
    t.x, t.y, t.z = (float(v) for v in T_world_camera[:3, 3])
    q.x, q.y, q.z, q.w = (float(v) for v in quat_xyzw_from_matrix(T_world_camera[:3, :3]))
    for k, cam_pts in sorted(ds.render_partial_clouds(objs, T_world_camera, 50).items()):
        msg.instances.append(
            InstanceCloud(instance_id=k + 1, cloud=xyz_to_pointcloud2(cam_pts.astype("float32")))
        )
    return msg


def test_unchanged_instances_are_reused_across_requests_and_the_switch_turns_it_off(fitting_node):
    assert fitting_node._fitter("full").config.reuse is not None  # on by default
    (result,) = fitting_node.set_parameters([Parameter("reuse_depth_tol_m", value=0.2)])
    assert not result.successful
    _, statuses, _ = fitting_node._fit_and_publish(_clouds_msg(), method="")
    assert [s.reused for s in statuses] == [False, False, False]
    _, statuses, timings = fitting_node._fit_and_publish(_clouds_msg(), method="")
    assert [s.reused for s in statuses] == [True, True, True]
    assert "refine" not in {t.stage for t in timings}
    # B taken away: A, beside it, is fitted anew; C, far off, is reused
    _, statuses, _ = fitting_node._fit_and_publish(_clouds_msg(drop=("B",)), method="")
    assert [s.reused for s in statuses] == [False, True]
    # refit_all (PlanGrasp.refit, after a round that placed nothing) fits all of them again
    msg = _clouds_msg(drop=("B",))
    _, statuses, _ = fitting_node._fit_and_publish(msg, method="", refit_all=True)
    assert [s.reused for s in statuses] == [False, False]
    _, statuses, _ = fitting_node._fit_and_publish(msg, method="")
    assert [s.reused for s in statuses] == [True, True]
    (result,) = fitting_node.set_parameters([Parameter("reuse_unchanged_fits", value=False)])
    assert result.successful and fitting_node._fitter("full").config.reuse is None
    _, statuses, _ = fitting_node._fit_and_publish(_clouds_msg(drop=("B",)), method="")
    assert not any(s.reused for s in statuses)
