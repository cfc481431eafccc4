"""Seeded scenes are reproducible and land in the source bin; config round trips."""

import numpy as np
import pytest

from rgbsq.errors import ConfigError, InvalidInputError
from rgbsq.sim.cell import Cell
from rgbsq.sim.config import CameraConfig, CellConfig


@pytest.fixture(scope="module")
def cell():
    c = Cell(CellConfig(robot="off"))
    yield c
    c.close()


def _poses(scene):
    return [(i.spec_name, i.T_world_object) for i in scene.instances]


def test_same_seed_same_scene_different_seed_differs(cell):
    a = _poses(cell.reset_scene(11, "builtin", 6))
    b = _poses(cell.reset_scene(11, "builtin", 6))
    c = _poses(cell.reset_scene(12, "builtin", 6))
    assert [n for n, _ in a] == [n for n, _ in b]
    for (_, Ta), (_, Tb) in zip(a, b, strict=True):
        np.testing.assert_allclose(Ta, Tb, atol=1e-9)
    differs = [n for n, _ in a] != [n for n, _ in c] or any(
        not np.allclose(Ta, Tc, atol=1e-3) for (_, Ta), (_, Tc) in zip(a, c, strict=False)
    )
    assert differs


def test_scene_settles_inside_source_bin(cell):
    scene = cell.reset_scene(4, "builtin", 8)
    assert scene.settled
    assert [i.id for i in scene.instances] == list(range(1, len(scene.instances) + 1))
    assert len(scene.instances) >= 6
    for inst in scene.instances:
        assert cell.in_bin(inst.id, "source")
        assert not cell.in_bin(inst.id, "target")


def test_gt_superquadric_world_matches_pose(cell):
    pytest.importorskip("rgbsq.sq")
    scene = cell.reset_scene(7, _exact_specs(), 3)
    sqs = cell.gt_superquadrics_world()
    for inst in scene.instances:
        sq = sqs[inst.id]
        spec = cell.spec(inst.id)
        np.testing.assert_allclose(sq.translation, inst.T_world_object[:3, 3], atol=1e-6)
        V = spec.vertices @ inst.T_world_object[:3, :3].T + inst.T_world_object[:3, 3]
        assert np.abs(sq.implicit(V)).max() < 1e-3  # the mesh lies on the world-frame SQ


def _exact_specs():
    from rgbsq.sim.objects import get_object_set

    return [s for s in get_object_set("builtin") if s.exact_sq is not None]


def test_config_from_dict_and_errors(tmp_path):
    cfg = CellConfig.from_dict({"robot": "off", "camera": {"fx": 500.0, "fy": 500.0}})
    assert cfg.camera.fx == 500.0 and cfg.robot == "off"
    y = tmp_path / "cell.yaml"
    y.write_text("robot: off\nsource_bin:\n  centre: [0.5, -0.3]\n")
    assert CellConfig.from_yaml(y).source_bin.centre == (0.5, -0.3)
    with pytest.raises(ConfigError, match="unknown keys"):
        CellConfig.from_dict({"camra": {}})
    with pytest.raises(ConfigError):
        CameraConfig(position=(0, 0, 1), look_at=(0, 0, 1))
    T = CameraConfig().T_world_camera
    np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(T[:3, 2], [0, 0, -1], atol=1e-9)  # optical z looks down
    assert np.linalg.det(T[:3, :3]) > 0


def test_default_layout_reachable_top_down():
    """Top-down TCP poses over both bins (3 cm inside the walls, floor to above the rim, two
    yaws) have analytic IK solutions for the default base pose."""
    kin = pytest.importorskip("rgbsq.robot.kinematics")
    cfg = CellConfig()
    T_base_world = np.linalg.inv(np.asarray(cfg.T_world_base))
    for b in (cfg.source_bin, cfg.target_bin):
        lx, ly, _ = b.inner_size
        for sx in (-1, 0, 1):
            for sy in (-1, 0, 1):
                for dz in (0.02, 0.10, 0.25):
                    for yaw in (0.0, np.pi / 2):
                        c, s = np.cos(yaw), np.sin(yaw)
                        T = np.eye(4)
                        T[:3, :3] = np.diag([1.0, -1.0, -1.0]) @ [[c, -s, 0], [s, c, 0], [0, 0, 1]]
                        T[:3, 3] = b.T_world_bin[:3, 3] + [
                            sx * (lx / 2 - 0.03), sy * (ly / 2 - 0.03), dz
                        ]  # fmt: skip
                        assert len(kin.ik_tcp(T_base_world @ T)) > 0, (b.centre, sx, sy, dz)


def test_sleeping_pile_wakes_on_contact(cell):
    """A settled scene is put to sleep (cheap steps) but a falling body still moves it."""
    from rgbsq.sim.objects import get_object_set

    scene = cell.reset_scene(3, "builtin", 8)  # a seed whose pile comes to rest
    assert scene.settled
    before = cell.object_poses()
    cell.step(120)
    after = cell.object_poses()
    assert max(np.abs(after[i] - before[i]).max() for i in before) < 1e-9  # asleep: no drift
    top = max(before, key=lambda i: before[i][2, 3])
    ball = next(s for s in get_object_set("builtin") if s.name == "builtin/cube")
    T = np.eye(4)
    T[:3, 3] = before[top][:3, 3] + [0.0, 0.0, 0.12]
    cell.add_object(ball, T)
    cell.step(240)
    hit = cell.object_poses()
    assert max(np.linalg.norm(hit[i][:3, 3] - before[i][:3, 3]) for i in before) > 1e-4


def test_a_slow_pile_is_handed_back_at_rest_with_a_longer_settle_cap(cell):
    """Seed 23 with 14 objects is still sliding at the dataset's cap (5 s + 40 steps per
    object): its first image would not show where the objects are a second later. The robot
    cell's cap (SimSessionConfig.settle_max_s) lets it come to rest."""
    short = cell.reset_scene(23, "builtin", 14)
    assert not short.settled
    scene = cell.reset_scene(23, "builtin", 14, settle_max_steps=30 * 240)
    assert scene.settled and scene.settle_steps > short.settle_steps
    before = cell.object_poses()
    cell.step(240)  # one more simulated second: nothing moves by more than a millimetre
    after = cell.object_poses()
    moved = [np.linalg.norm(after[i][:3, 3] - before[i][:3, 3]) for i in before]
    assert max(moved) < 1e-3
    with pytest.raises(InvalidInputError, match="settle_max_steps"):
        cell.reset_scene(0, "builtin", 2, settle_max_steps=-1)


def test_a_plate_pressed_into_the_bin_floor_comes_back_up(cell):
    # A finger pressing a U-channel's 6 mm base into the floor embeds it; the contact must
    # resolve it upwards (with a 1 cm physics floor it left through the floor's underside)
    from rgbsq.sim.builtin_objects import builtin_specs

    spec = next(s for s in builtin_specs() if s.name == "builtin/u_channel")
    cell.reset_scene(0, [spec], 0)
    T = cell.config.source_bin.T_world_bin.copy()
    floor_z = float(T[2, 3])
    T[2, 3] += -0.009 - float(spec.vertices[:, 2].min())  # lowest point 9 mm into the floor
    iid = cell.add_object(spec, T)
    cell.step(240)
    lowest = cell.p.getAABB(cell.body_id(iid), physicsClientId=cell.client)[0][2]
    assert lowest > floor_z - 0.002, f"lowest point {lowest:.4f} m, floor at {floor_z} m"
    assert cell.in_bin(iid, "source")
