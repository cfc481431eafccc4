"""The built-in generated object catalogue.

All objects have at least one width <= 70 mm so a Robotiq 2F-85 (85 mm stroke) can close on
them. SQ-shaped objects (boxes, cylinders, spheres, ellipsoids, rounded shapes) are meshed
directly from their superquadric, so their :attr:`ObjectSpec.gt_superquadric` is exact. The
composite ones (bottles, cups, brackets) get a fitted gt SQ (see :mod:`rgbsq.sim.gt`).

Densities [kg/m^3] are rough: 250 (card/foam packaging), 700 (wood, filled plastic),
1200 (solid plastic), 2500 (glass), 2700 (aluminium brackets).
"""

from __future__ import annotations

import numpy as np

from rgbsq.sim import meshes
from rgbsq.sim.objects import ObjectSpec, SQParams

_RENDER_RES = (20, 40)  # (n_eta, n_omega) of SQ render meshes
_COLLISION_RES = (8, 12)  # coarser hull for physics


def _sq_spec(
    name: str,
    half: tuple[float, float, float],
    shapes: tuple[float, float],
    density: float,
    color: tuple[float, float, float],
    material: str = "diffuse",
    friction: float = 0.8,
) -> ObjectSpec:
    V, F = meshes.superquadric_mesh(half, shapes, *_RENDER_RES)
    vol, com = meshes.volume_and_centroid(V, F)
    a1, a2, a3 = half
    e1, e2 = shapes
    prim, parts = None, ()
    if e1 <= 0.1 and e2 <= 0.1:
        prim = ("box", tuple(half))
    elif e1 <= 0.1 and e2 == 1.0 and a1 == a2:
        prim = ("cylinder", (a1, 2 * a3))
    elif e1 == e2 == 1.0 and a1 == a2 == a3:
        prim = ("sphere", (a1,))
    else:
        parts = (meshes.superquadric_mesh(half, shapes, *_COLLISION_RES)[0],)
    return ObjectSpec(
        name=f"builtin/{name}",
        source="builtin",
        vertices=V,
        faces=F,
        mass=density * vol,
        friction=friction,
        material=material,
        color=color,
        collision_parts=parts,
        collision_primitive=prim,
        centre_of_mass=tuple(com),
        exact_sq=SQParams(scales=np.array(half, float), shapes=np.array(shapes, float)),
    )


def _composite_spec(
    name: str,
    render: meshes.Mesh,
    parts: list[np.ndarray],
    density: float,
    color: tuple[float, float, float],
    material: str = "diffuse",
) -> ObjectSpec:
    V, F = render
    # centre the object frame on its bounding-box centre
    c = (V.max(axis=0) + V.min(axis=0)) / 2.0
    V = V - c
    parts = [p - c for p in parts]
    vol, com = meshes.volume_and_centroid(V, F)
    return ObjectSpec(
        name=f"builtin/{name}",
        source="builtin",
        vertices=V,
        faces=F,
        mass=density * vol,
        material=material,
        color=color,
        collision_parts=tuple(parts),
        centre_of_mass=tuple(com),
    )


def _bottle(name, radius, height, neck_r, color, material, density=900.0) -> ObjectSpec:
    body_h, shoulder_h = 0.62 * height, 0.18 * height
    b = 0.004
    body = [(0, 0), (radius - b, 0), (radius, b), (radius, body_h), (neck_r, body_h + shoulder_h)]
    profile = np.array([*body, (neck_r, height), (0, height)], float)
    render = meshes.revolve(profile, 40)
    lower = meshes.revolve(np.array([*body, (0, body_h + shoulder_h)], float), 16)[0]
    neck = meshes.revolve(
        np.array([(0, body_h + shoulder_h), (neck_r, body_h + shoulder_h), (neck_r, height),
                  (0, height)], float), 12)[0]  # fmt: skip
    return _composite_spec(name, render, [lower, neck], density, color, material)


def _cup(name, radius, height, wall, color, density=1100.0) -> ObjectSpec:
    floor = 0.006
    profile = np.array(
        [(0, 0), (radius, 0), (radius, height), (radius - wall, height),
         (radius - wall, floor), (0, floor)], float)  # fmt: skip
    render = meshes.revolve(profile, 40)
    parts = [meshes.revolve(np.array([(0, 0), (radius, 0), (radius, floor), (0, floor)]), 16)[0]]
    # The wall is a 16-gon of boxes inscribed in the visual radius: outer corners on the circle,
    # faces at most r (1 - cos(pi/16)) = 2 % inside it, inner corners overlapping so there are no
    # gaps. (Boxes longer than the chord made corners stick out 3.4 mm beyond the drawn cup, and
    # the 2F-85 pads stalled on them.)
    n = 16
    half_angle = np.pi / n
    seg = 2 * radius * np.sin(half_angle)
    face = radius * np.cos(half_angle)
    for k in range(n):
        th = 2 * np.pi * k / n
        Vb, _ = meshes.box_mesh((wall, seg, height - floor), (face - wall / 2, 0, 0))
        c, s = np.cos(th), np.sin(th)
        R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
        parts.append(Vb @ R.T + [0, 0, floor + (height - floor) / 2])
    return _composite_spec(name, render, parts, density, color)


def _boxes_spec(name, boxes, color, density=2700.0, material="specular") -> ObjectSpec:
    """Union of axis-aligned boxes [(extents, centre), ...] (brackets, channels)."""
    ms = [meshes.box_mesh(e, c) for e, c in boxes]
    return _composite_spec(name, meshes.merge(ms), [m[0] for m in ms], density, color, material)


def builtin_specs() -> list[ObjectSpec]:
    """The fixed built-in catalogue (deterministic; 26 objects)."""
    box, cyl = (0.1, 0.1), (0.1, 1.0)
    s = _sq_spec
    specs = [
        s("box_small", (0.025, 0.02, 0.015), box, 400, (0.85, 0.55, 0.25)),
        s("box_flat", (0.04, 0.03, 0.0125), box, 400, (0.80, 0.80, 0.70)),
        s("box_long", (0.06, 0.02, 0.02), box, 500, (0.30, 0.60, 0.85)),
        s("cube", (0.0225, 0.0225, 0.0225), box, 700, (0.90, 0.20, 0.20)),
        s("box_tall", (0.025, 0.025, 0.045), box, 250, (0.95, 0.85, 0.30)),
        s("soap_bar", (0.045, 0.03, 0.015), (0.35, 0.35), 1000, (0.95, 0.95, 0.90)),
        s("rounded_block", (0.03, 0.025, 0.02), (0.5, 0.3), 700, (0.40, 0.75, 0.40)),
        s("can_small", (0.03, 0.03, 0.04), cyl, 800, (0.75, 0.75, 0.78), "specular"),
        s("can_tall", (0.033, 0.033, 0.06), cyl, 500, (0.85, 0.10, 0.15), "specular"),
        s("puck", (0.035, 0.035, 0.015), cyl, 1200, (0.15, 0.15, 0.15)),
        s("rod", (0.015, 0.015, 0.06), cyl, 1200, (0.60, 0.40, 0.80)),
        s("jar_lid", (0.035, 0.035, 0.01), (0.2, 1.0), 1000, (0.95, 0.60, 0.10)),
        s("ball", (0.03, 0.03, 0.03), (1.0, 1.0), 300, (0.95, 0.45, 0.10)),
        s("ball_small", (0.02, 0.02, 0.02), (1.0, 1.0), 1100, (0.20, 0.55, 0.95)),
        s("egg", (0.022, 0.022, 0.03), (1.0, 1.0), 1000, (0.95, 0.90, 0.80)),
        s("ellipsoid_flat", (0.045, 0.03, 0.018), (1.0, 1.0), 600, (0.55, 0.80, 0.95)),
        s("pillow", (0.035, 0.03, 0.018), (0.6, 0.6), 300, (0.90, 0.70, 0.80)),
        s("spindle", (0.025, 0.025, 0.045), (1.5, 1.0), 700, (0.50, 0.35, 0.20)),
        s("diamond", (0.03, 0.03, 0.025), (1.6, 1.6), 700, (0.30, 0.85, 0.80)),
        s("glass_block", (0.03, 0.03, 0.03), (0.3, 0.3), 2500, (0.85, 0.95, 0.95), "transparent"),
        _bottle("bottle", 0.03, 0.17, 0.012, (0.20, 0.70, 0.30), "diffuse"),
        _bottle("glass_bottle", 0.028, 0.15, 0.011, (0.70, 0.85, 0.80), "transparent", 1400),
        _cup("cup", 0.035, 0.085, 0.004, (0.95, 0.95, 0.95)),
        _cup("mug_small", 0.03, 0.07, 0.005, (0.25, 0.35, 0.75)),
        _boxes_spec(
            "l_bracket",
            [((0.07, 0.03, 0.008), (0.0, 0.0, 0.004)), ((0.008, 0.03, 0.05), (0.031, 0.0, 0.029))],
            (0.70, 0.72, 0.75),
        ),
        _boxes_spec(
            "u_channel",
            [
                ((0.06, 0.03, 0.006), (0, 0, 0.003)),
                ((0.006, 0.03, 0.03), (-0.027, 0, 0.021)),
                ((0.006, 0.03, 0.03), (0.027, 0, 0.021)),
            ],
            (0.60, 0.62, 0.55),
        ),
    ]
    return specs
