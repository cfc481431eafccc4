"""Start hypotheses for the refinement, derived from one network prediction.

A single-view partial cloud often fits several SQs about as well: the network's rotation may
put the right extents on the wrong axes (a box's long side along its short one), and boxes seen
from above look alike after a 90° turn about the viewing ray. Rather than refine the one guess
into the nearest local minimum, :func:`network_hypotheses` lists the guesses that these
ambiguities make equally plausible; :func:`rgbsq.fitting.optim_fitter.fit_superquadric`
(``inits=``) screens them together with the batched partial-aware cost and polishes the best.

Hypotheses (all keep the network's scales and exponents on their axes):

* the prediction itself;
* its 5 other axis assignments ``R @ P`` (P a proper signed permutation): the SQ turned so that
  each of its axes points where another one did (the 24 cube rotations modulo the SQ's own
  180° symmetries leave exactly these 6);
* the prediction turned 90° about the viewing ray through its centre (near-box tops);
* optionally extra SQs (e.g. the optimisation fitter's cheapest PCA starts).
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import permutations

import numpy as np
import numpy.typing as npt

from rgbsq.sq import Superquadric


def _axis_permutations() -> list[np.ndarray]:
    """The 6 proper permutation matrices (3, 3) (one sign fixed so det = +1), identity first."""
    out = []
    for order in permutations(range(3)):
        P = np.eye(3)[:, list(order)]
        if np.linalg.det(P) < 0:
            P[:, 2] *= -1.0
        out.append(P)
    return out


_PERMS = _axis_permutations()


def _turn_about(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation (3, 3) by ``angle`` [rad] about the unit ``axis`` (3,) (Rodrigues)."""
    k = axis / np.linalg.norm(axis)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


def network_hypotheses(
    sq: Superquadric,
    viewpoint: npt.ArrayLike = (0.0, 0.0, 0.0),
    extra: Sequence[Superquadric] = (),
) -> list[Superquadric]:
    """Hypotheses (7 + len(extra)) around ``sq`` (same frame as ``viewpoint`` (3,) [m]).

    The first is ``sq`` itself; see the module docstring for the others.
    """
    R, t = sq.rotation, sq.translation
    out = [sq.replace(rotation=R @ P) for P in _PERMS]
    ray = t - np.asarray(viewpoint, dtype=float)
    if np.linalg.norm(ray) > 1e-9:
        out.append(sq.replace(rotation=_turn_about(ray, np.pi / 2) @ R))
    out.extend(extra)
    return out
