"""The arm-in-view check from joint angles, against the simulator's rendered robot pixels."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rgbsq.cell import PickConfig, plan_pick
from rgbsq.cell.arm_view import HeldObject, SourceBinView
from rgbsq.errors import InvalidInputError
from rgbsq.robot import Q_HOME, fk_tcp
from rgbsq.sim.config import CellConfig

CELL = CellConfig()


def _top_down(x, y, z):
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = [x, y, z]
    return T


def _bin_region(view: SourceBinView) -> np.ndarray:
    w, h = view.size
    v, u = np.mgrid[0:h, 0:w]
    return view.covers(np.stack([u, v], axis=-1).astype(float))


@pytest.fixture(scope="module")
def sim_cell():
    pytest.importorskip("pybullet")
    from rgbsq.sim.cell import Cell

    cell = Cell(CELL)
    if cell.robot is None:
        pytest.skip("the simulated cell has no arm")
    yield cell
    cell.close()


def test_clear_frames_show_no_robot_pixel_in_the_source_bin(sim_cell):
    """Along whole picks (four grasps over the source bin), every frame the check calls clear
    renders no robot pixel in the bin's region, and every frame with one is flagged; the
    transfer leaves the view part-way, the descent never does."""
    from rgbsq.sim.cell import SEG_ROBOT

    view = SourceBinView.of(CELL)  # 25 px margin
    region = _bin_region(SourceBinView.of(CELL, margin_px=0.0))
    centre = CELL.source_bin.T_world_bin[:3, 3]
    cfg = PickConfig()
    flagged = clear = shown = 0
    for dx, dy in ((0.0, 0.0), (0.15, 0.10), (-0.15, -0.10), (0.15, -0.10)):
        plan = plan_pick(_top_down(*(centre + np.array([dx, dy, 0.04]))), 0.06, Q_HOME, CELL, cfg)
        steps = {s.name: s.trajectory.positions for s in plan.steps if s.kind == "arm"}
        start = view.clear_from(steps["transfer"])
        assert start is not None and 0 < start < len(steps["transfer"]) - 1, start
        assert view.clear_from(steps["descend"]) is None
        assert view.clear_from(steps["lower"]) == 0 and view.clear_from(steps["retreat"]) == 0
        for name, positions in steps.items():
            for q in positions[:: max(1, len(positions) // 4)]:
                sim_cell.robot.reset_joints(q)
                robot_px = int(((sim_cell.render().segmentation == SEG_ROBOT) & region).sum())
                if view.arm_hides_bin(q):
                    flagged += 1
                    shown += robot_px > 0
                else:
                    clear += 1
                    assert robot_px == 0, (name, q, robot_px)
    assert flagged > 10 and clear > 10, (flagged, clear)
    print(f"flagged {flagged}, of them showing robot pixels {shown}; clear {clear}")
    assert shown >= 0.9 * flagged, (shown, flagged)  # conservative, not blind


def _pose_object(cell, body, T_world_object):
    cell.p.resetBasePositionAndOrientation(
        body,
        T_world_object[:3, 3],
        Rotation.from_matrix(T_world_object[:3, :3]).as_quat(),
        physicsClientId=cell.client,
    )


def test_a_carried_bottle_counts_until_it_too_has_left_the_view(sim_cell):
    """An upright bottle lifted by its cap hangs 16 cm below the gripper, and its fit shows only
    the cap. Along the transfer, every frame the check calls clear with the carried object
    renders neither robot nor bottle pixels in the bin's region; where the arm alone would have
    cleared, the bottle still shows there."""
    from rgbsq.sim.builtin_objects import builtin_specs
    from rgbsq.sim.cell import SEG_ROBOT

    spec = next(s for s in builtin_specs() if s.name.endswith("/bottle"))
    floor = CELL.source_bin.T_world_bin[:3, 3]
    T_world_grasp = _top_down(*(floor + np.array([0.1, 0.0, 0.16])))
    # the bottle's axis up (against the approach), its SQ centre 8 cm below the TCP
    T_tcp_object = np.eye(4)
    T_tcp_object[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T_tcp_object[:3, 3] = np.array([0.0, 0.0, 0.08]) - T_tcp_object[:3, :3] @ (
        spec.gt_superquadric.translation
    )
    cap = T_world_grasp[:3, 3] + np.array([0.0, 0.0, 0.005])
    held = HeldObject.around(T_world_grasp, cap, [0.012, 0.012, 0.006], floor_z=floor[2])
    plan = plan_pick(T_world_grasp, 0.06, Q_HOME, CELL)
    transfer = next(s for s in plan.steps if s.name == "transfer").trajectory.positions
    T_world_base = np.asarray(CELL.T_world_base, dtype=float)
    view = SourceBinView.of(CELL)
    region = _bin_region(SourceBinView.of(CELL, margin_px=0.0))
    start_arm, start_held = view.clear_from(transfer), view.clear_from(transfer, held)
    assert start_held is not None and start_arm < start_held < len(transfer) - 1
    instance = sim_cell.add_object(spec, np.eye(4))
    body = sim_cell._instances[instance].body
    try:
        for q in transfer[start_held:]:
            _pose_object(sim_cell, body, T_world_base @ fk_tcp(q) @ T_tcp_object)
            sim_cell.robot.reset_joints(q)
            seg = sim_cell.render().segmentation
            assert not ((seg == SEG_ROBOT) | (seg == instance))[region].any(), q
        q = transfer[start_arm]
        _pose_object(sim_cell, body, T_world_base @ fk_tcp(q) @ T_tcp_object)
        sim_cell.robot.reset_joints(q)
        assert (sim_cell.render().segmentation == instance)[region].any()
    finally:
        sim_cell.remove_object(instance)


def test_a_path_that_ends_in_view_is_never_clear_and_bad_input_is_refused():
    view = SourceBinView.of(CELL)
    centre = CELL.source_bin.T_world_bin[:3, 3]
    plan = plan_pick(_top_down(*centre[:2], 0.04 + centre[2]), 0.06, Q_HOME, CELL, PickConfig())
    q_grasp = plan.joints["grasp"]
    assert view.arm_hides_bin(q_grasp) is True
    assert view.clear_from(np.stack([plan.joints["transfer"], q_grasp])) is None
    assert view.clear_from(np.stack([q_grasp, plan.joints["transfer"]])) == 1
    hides = view.arm_hides_bin(np.stack([q_grasp, plan.joints["transfer"]]))
    assert hides.tolist() == [True, False]
    with pytest.raises(InvalidInputError):
        view.arm_hides_bin(np.full(6, np.nan))
    with pytest.raises(InvalidInputError):
        SourceBinView.of(CELL, margin_px=-1.0)
