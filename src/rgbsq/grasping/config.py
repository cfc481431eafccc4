"""Configuration of the grasp planner and the geometry of the Robotiq 2F-85 used for collisions.

TCP frame (same as :mod:`rgbsq.robot.gripper`): origin midway between the finger pads,
``z`` = approach (the direction the gripper moves towards the object), ``x`` = closing direction
(the fingers move along ±x), ``y = z × x`` along the pad width.

The gripper boxes default to the collision shapes of the simulated 2F-85
(:mod:`rgbsq.robot.urdf`: pads and the finger bars behind them, the housing and coupling), so a
grasp whose fingers would hit something in the simulator is rejected here; ``padding`` adds a
few millimetres on every side. They are parameters, not a CAD model of the real gripper.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from rgbsq.errors import ConfigError
from rgbsq.robot import urdf as _urdf
from rgbsq.robot.gripper import TCP_OFFSET_M

#: stroke of the Robotiq 2F-85 [m] (also ``rgbsq.robot.gripper.GAP_MAX_M``)
STROKE_2F85_M = 0.085
# the simulated gripper, in the TCP frame: fingers from the pad tips to the housing face
_TIP_AHEAD = _urdf.PAD_LENGTH / 2
_PALM_FACE = TCP_OFFSET_M - _urdf.COUPLING_HEIGHT - _urdf.BODY_HEIGHT  # TCP -> housing face


def _check_range(obj: object, name: str, lo: float, hi: float) -> None:
    value = getattr(obj, name)
    if not isinstance(value, (int, float)) or not math.isfinite(value) or not lo <= value <= hi:
        raise ConfigError(
            f"{type(obj).__name__}.{name} must be a number in [{lo}, {hi}], got {value!r}"
        )


@dataclass(frozen=True)
class GripperGeometry:
    """Collision boxes of the 2F-85 in the TCP frame [m] (see the module docstring for axes).

    stroke: maximum opening between the pads.
    finger_thickness: finger extent along x (outside the pad face).
    finger_width: finger extent along y (pad width).
    tip_ahead: distance from the TCP to the fingertips along +z.
    finger_length: fingertip to housing (palm face) along z.
    palm_size: housing box (x, y, z) behind the fingers, the coupling included.
    wrist_size: the UR wrist / flange box (x, y, z) behind the housing (0 disables it).
    padding: added on every side of every box (MoveIt's link_padding; 2–5 mm advised;
        2 mm by default, see ``GraspPlannerConfig.voxel_size``).
    """

    stroke: float = STROKE_2F85_M
    finger_thickness: float = _urdf.PAD_THICKNESS + _urdf.BAR_THICKNESS
    finger_width: float = max(_urdf.PAD_WIDTH, _urdf.BAR_WIDTH)
    tip_ahead: float = _TIP_AHEAD
    finger_length: float = _TIP_AHEAD + _PALM_FACE
    palm_size: tuple[float, float, float] = (
        *_urdf.BODY_SIZE_XY,
        _urdf.COUPLING_HEIGHT + _urdf.BODY_HEIGHT,
    )
    wrist_size: tuple[float, float, float] = (0.090, 0.090, 0.100)
    padding: float = 0.002

    def __post_init__(self) -> None:
        _check_range(self, "stroke", 0.01, 0.3)
        _check_range(self, "finger_thickness", 0.001, 0.05)
        _check_range(self, "finger_width", 0.005, 0.1)
        _check_range(self, "tip_ahead", 0.0, 0.05)
        _check_range(self, "finger_length", 0.01, 0.2)
        _check_range(self, "padding", 0.0, 0.02)
        if self.tip_ahead >= self.finger_length:
            raise ConfigError(
                f"tip_ahead ({self.tip_ahead}) must be smaller than finger_length "
                f"({self.finger_length})"
            )
        for name in ("palm_size", "wrist_size"):
            size = tuple(getattr(self, name))
            if len(size) != 3 or not all(
                isinstance(v, (int, float)) and 0 <= v <= 0.5 for v in size
            ):
                raise ConfigError(
                    f"GripperGeometry.{name} must be 3 sizes in [0, 0.5] m, got {size}"
                )

    @property
    def palm_behind(self) -> float:
        """Distance [m] from the TCP back to the palm face (along −z)."""
        return self.finger_length - self.tip_ahead


@dataclass(frozen=True)
class GraspPlannerConfig:
    """Every tunable of :class:`rgbsq.grasping.GraspPlanner` (lengths [m], angles [deg]).

    Sampling (hidden-superquadric style, superquadrics.md §9):
      spin_step_deg: step of the gripper spin about each closing axis (15 → 24 per axis).
      max_tilt_deg: approaches more than this from straight down are dropped ("approach_limit").
      flat_eps: an exponent below this makes a face flat enough to slide grasps along it.
      slide_step, max_slides: sliding step and maximum steps per side along a flat axis.
      slide_margin: a slid grasp line stays this far inside the SQ extent.
      sym_eps, sym_scale_tol: ε2 within sym_eps of 1 and |a1 − a2| below sym_scale_tol·max(a1, a2)
        make the SQ axisymmetric: the closing direction then also turns about its z axis.
      sym_step_deg: step of that turn.
      pointy_eps: ε2 above this points the SQ's section at its x and y axes (a rhombus at 2,
        how a box is fitted when turned 45° in its frame): closing along those axes meets
        corners, so the sampling also closes along the normals of the section's faces.
      opening_margin: the fingers open to width + opening_margin, at most the stroke.
      min_opening_margin: an SQ width is graspable while width + min_opening_margin ≤ stroke
        (wider: "too_wide"); between the two margins the fingers open fully.
      palm_clearance: the palm stays this far from the target's surface along the approach.
      min_pad_overlap: fingertips reach at least this deep past the target's near surface.
      line_on_pad: the grasp line (the contacts) lies at least this far inside the pad tips;
        grasps near the top of low objects use lines above the centre (line_heights).
      shallow_max_height: objects at most this tall along the approach, with near-vertical
        sides at the pads, may be held with the tips only min_pad_overlap below their top.
      depth_step, n_depths: extra grasp depths (backed off from the deepest) per grasp line;
        the shallowest allowed depth is added when the steps stop short of it.
      horizontal_lines: also close along world-horizontal directions (each SQ axis's horizontal
        projection, its perpendicular, both turned by ±sym_step_deg), so tilted and lying SQs
        get straight-down grasps; such lines must be antipodal (max_contact_angle_deg).
      line_heights: heights of those lines above the SQ centre, as fractions of its half
        height along world up (grasps near the top of low objects).
      box_max_line_height: on the box of a cloud (:mod:`rgbsq.grasping.cloud_box`: the box
        fallback and the obb baseline) taller than shallow_max_height, grasps whose line lies
        above this fraction of the box's half height over its centre are dropped ("box_top").
        The box gives every object vertical sides; a ball's, a lying bottle's or a cup's
        slope near its top, where the pads of a grasp at 0.7 of the box's half height hold
        only its top ~12 mm (README, "Box grasps near the top").
      max_contact_angle_deg: largest angle between a horizontal line and either contact normal.
      floor_margin: with a bin, the deepest depth keeps the padded gripper this far above the
        bin floor (placements that would touch the floor are not sampled).
    Quality gate (paper §III-D): a grasp is kept if both contact regions have mean C̄_k > sigma.
      region_size: edge of the cubic cells that split an SQ's surface samples into regions.
    Motion / collision:
      standoff: pre-grasp distance along −approach; the approach sweep covers it.
      lift: retreat height along world +z after closing.
      lift_samples: poses checked along the lift (tilted grasps; a vertical lift is inside
        the approach sweep when lift ≤ standoff).
      voxel_size: cell of the observed-cloud voxel sets in the planning scene. With 10 mm
        cells and 4 mm gripper padding a finger "touched" a neighbour up to ~1 cm away; in
        the simulated cell (``rgbsq eval pick-physics``, true SQs, 8 scenes) that left 40 %
        of the objects with no grasp (clearance 0.61–0.67); 5 mm cells and 2 mm padding gave
        clearance 0.80 at GSR 1.0 (67/67 picks).
      unsegmented_attach, unsegmented_over_margin: which unsegmented points (bin content in
        no instance) belong to a fitted object and may touch the fingers when it is the
        target; the others are obstacles to every grasp
        (:func:`rgbsq.grasping.unsegmented.unsegmented_owners`). Points within
        ``unsegmented_attach`` (radial distance) of an SQ are its fringe (8 mm: the half
        diagonal of a 5 mm voxel plus a few mm of fit error); a connected piece of the rest
        standing mostly over an SQ's section grown by ``unsegmented_over_margin`` and above its
        centre is part of it (the wall tops of a U-channel standing open side up, 6 mm thick
        beside the floor it is fitted as: without this rule, one U-channel alone per scene
        over 40 seeds had 30 placed, with it 39, with no obstacles 38; see the README).
      sq_mesh_resolution: SQ mesh resolution for the convex hulls.
    Reachability:
      branch_tol_rad: max joint change between pre-grasp, grasp and lift on one IK branch.
    Ranking:
      top_down_tol: grasps whose top-down scores differ by less than this are tied and ordered
        by distance to the SQ's centre of mass, those with width + opening_margin > stroke
        (the fingers open fully) after the others (:mod:`rgbsq.grasping.ranking`).
      com_resolution: centre-of-mass distances within the same step of this size are tied
        too, and ordered by how far the contact normals turn from the closing axis (a grasp
        square to a box's faces before one turned 10° onto its edges).
      square_tol_deg: a grasp whose closing axis turns more than this from a contact's surface
        normal (for cloud grasps: from the footprint's sides) ranks after the square ones of its
        top-down tie group, as the tight ones do (0 = no such tier). A pad closing at an angle
        onto a flat face holds it by one edge: U-channels closed 11° or 15° off their faces
        slipped in the lift (``rgbsq eval pick-physics --perception pipeline --only u_channel``).
      max_ranked: grasps returned; checking stops early once they are known (see
        :mod:`rgbsq.grasping.planner`; exhaustive=True checks all, and the rejection counts
        then cover every candidate).
    Observation check:
      cloud_check: keep a grasp only where the target's observed cloud has points between the
        pads reaching min_pad_overlap above the fingertips (:mod:`rgbsq.grasping.cloud_check`);
        catches grasps planned on a fit that is off the real object.
      finger_clearance: with cloud_check, the fingers open wider than width + opening_margin
        (up to the stroke) where that is needed for them to come down this far beside the
        target's measured points (a fit narrower than the object, or off its centre); 0 = no
        widening (:func:`rgbsq.grasping.cloud_check.cloud_opening`).
      cloud_fallback: objects left with no valid SQ grasp (every SQ candidate checked) whose
        SQ stands no higher than cloud_fallback_max_top above the bin floor get straight-down
        grasps read off their measured cloud (:mod:`rgbsq.grasping.cloud_grasps`: an upright
        U-channel fitted as the plate of its inner floor), checked the same way and listed
        after every SQ grasp.
      cloud_fallback_max_top: [m] the fallback's gate (:func:`rgbsq.grasping.cloud_grasps.
        wants_cloud_grasps`): an SQ this low gives no SQ grasp room for its pads, so the
        cloud says more than the SQ; a taller SQ that keeps no grasp is fitted well enough to
        say the object is blocked or round, where cloud grasps failed (under ToF noise, in
        process, seeds 0-3: 6 of 11 such picks failed, 5 of them on one spindle).
      box_fallback: objects still left with no valid grasp (after every SQ candidate and the
        cloud fallback) get the SQ sampler's grasps on the gravity-aligned box of their
        measured cloud (:func:`rgbsq.grasping.cloud_box.cloud_box`, what the ``obb``
        baseline plans on), no quality gate, checked the same way and listed after every
        other grasp (source "box"): a fit the quality gate turns down, or one whose faces
        the fingers cannot reach, no longer leaves a graspable object in the bin.
      unexplained_share: an SQ that leaves more than this share of its object's measured cloud
        farther than ``unexplained_distance`` [m] outside its surface (radial distance,
        :func:`rgbsq.grasping.quality_gate.unexplained_share`) does not describe the object, and
        the object gets no SQ grasps: only the fallbacks' (with box_fallback). The quality gate
        cannot see this: it asks whether the SQ's surface has cloud points on it, not whether the
        cloud has SQ around it. An L-bracket lying on its side, fitted as the thin plate of one
        arm, left 33-36 % of its cloud more than 10 mm outside, and SQ grasps 69-75 mm wide, across
        the bracket's length, failed 6 of 10 times (seeds 200-223, in process, two runs; its other
        grasps 1 of 18); the other fits of its scene left at most 13 % outside (the planning rounds
        of ``rgbsq eval pick-physics --perception pipeline --seed 208``, read by a throwaway
        script; under ToF noise up to 50 %: a mug and a long box fitted off their clouds). Off (1.0
        = never) by default: in one in-process run over those seeds with 0.30 the L-brackets were
        picked 10 of 12 times, but the run placed 248 of 263 objects against 257 and 258 without
        the rule, and one scene stopped with five objects left and no grasp: an instance whose mask
        holds two objects leaves much of its cloud outside an SQ fitted to one of them, and the box
        of both is too wide for the stroke where the SQ's grasps had served.
      unexplained_distance: [m] see unexplained_share (beyond fit error and depth noise).
    """

    spin_step_deg: float = 15.0
    max_tilt_deg: float = 60.0
    flat_eps: float = 0.5
    slide_step: float = 0.015
    max_slides: int = 4
    slide_margin: float = 0.012
    sym_eps: float = 0.1
    sym_scale_tol: float = 0.1
    sym_step_deg: float = 22.5
    pointy_eps: float = 1.5
    opening_margin: float = 0.010
    min_opening_margin: float = 0.004
    palm_clearance: float = 0.005
    min_pad_overlap: float = 0.010
    line_on_pad: float = 0.003
    shallow_max_height: float = 0.04
    depth_step: float = 0.008
    n_depths: int = 3
    floor_margin: float = 0.001
    horizontal_lines: bool = True
    line_heights: tuple[float, ...] = (0.0, 0.4, 0.7)
    box_max_line_height: float = 0.4
    max_contact_angle_deg: float = 20.0
    sigma: float = 0.5
    region_size: float = 0.02
    standoff: float = 0.10
    lift: float = 0.10
    lift_samples: int = 3
    voxel_size: float = 0.005
    unsegmented_attach: float = 0.008
    unsegmented_over_margin: float = 0.010
    sq_mesh_resolution: int = 24
    branch_tol_rad: float = 1.0
    top_down_tol: float = 0.02
    com_resolution: float = 0.005
    square_tol_deg: float = 5.0
    max_ranked: int = 20
    exhaustive: bool = False
    cloud_check: bool = True
    finger_clearance: float = 0.004
    cloud_fallback: bool = True
    cloud_fallback_max_top: float = 0.02
    box_fallback: bool = True
    unexplained_share: float = 1.0
    unexplained_distance: float = 0.010
    gripper: GripperGeometry = GripperGeometry()

    def __post_init__(self) -> None:
        ranges = {
            "spin_step_deg": (1.0, 180.0),
            "max_tilt_deg": (0.0, 180.0),
            "flat_eps": (0.0, 2.0),
            "slide_step": (0.002, 0.2),
            "max_slides": (0, 50),
            "slide_margin": (0.0, 0.1),
            "sym_eps": (0.0, 1.0),
            "sym_scale_tol": (0.0, 1.0),
            "sym_step_deg": (1.0, 90.0),
            "pointy_eps": (1.0, 2.0),
            "opening_margin": (0.0, 0.05),
            "finger_clearance": (0.0, 0.02),
            "min_opening_margin": (0.0, 0.05),
            "palm_clearance": (0.0, 0.05),
            "min_pad_overlap": (0.0, 0.05),
            "line_on_pad": (0.0, 0.05),
            "shallow_max_height": (0.0, 0.5),
            "box_max_line_height": (0.0, 0.99),
            "depth_step": (0.001, 0.05),
            "n_depths": (1, 10),
            "floor_margin": (0.0, 0.05),
            "max_contact_angle_deg": (0.0, 45.0),
            "sigma": (0.0, 1.0),
            "region_size": (0.002, 0.5),
            "standoff": (0.0, 0.5),
            "lift": (0.0, 0.5),
            "lift_samples": (0, 20),
            "voxel_size": (0.002, 0.05),
            "unsegmented_attach": (0.0, 0.05),
            "unsegmented_over_margin": (0.0, 0.05),
            "sq_mesh_resolution": (8, 96),
            "branch_tol_rad": (0.05, 6.3),
            "top_down_tol": (0.0, 2.0),
            "com_resolution": (0.0, 0.1),
            "square_tol_deg": (0.0, 90.0),
            "max_ranked": (1, 100000),
            "cloud_fallback_max_top": (0.0, 1.0),
            "unexplained_share": (0.0, 1.0),
            "unexplained_distance": (0.0, 0.1),
        }
        for f in fields(self):
            if f.name in ranges:
                _check_range(self, f.name, *ranges[f.name])
        for name in ("max_slides", "n_depths", "lift_samples", "sq_mesh_resolution", "max_ranked"):
            if not isinstance(getattr(self, name), int):
                raise ConfigError(
                    f"GraspPlannerConfig.{name} must be an int, got {getattr(self, name)!r}"
                )
        heights = tuple(self.line_heights)
        if not heights or not all(isinstance(h, (int, float)) and 0.0 <= h < 1.0 for h in heights):
            raise ConfigError(
                f"GraspPlannerConfig.line_heights must be fractions in [0, 1), got {heights}"
            )
        object.__setattr__(self, "line_heights", tuple(float(h) for h in heights))
        if not isinstance(self.gripper, GripperGeometry):
            raise ConfigError(
                f"gripper must be a GripperGeometry, got {type(self.gripper).__name__}"
            )
        if self.min_opening_margin > self.opening_margin:
            raise ConfigError(
                f"min_opening_margin ({self.min_opening_margin}) must not exceed opening_margin "
                f"({self.opening_margin})"
            )
        if self.opening_margin >= self.gripper.stroke:
            raise ConfigError(
                f"opening_margin ({self.opening_margin}) must be below the stroke "
                f"({self.gripper.stroke})"
            )
