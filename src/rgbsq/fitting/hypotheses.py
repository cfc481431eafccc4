"""Start hypotheses for the refinement, derived from one network prediction.

A single-view partial cloud often fits several SQs about as well: the network's rotation may
put the right extents on the wrong axes (a box's long side along its short one), and boxes seen
from above look alike after a 90° turn about the viewing ray. Rather than refine the one guess
into the nearest local minimum, :func:`network_hypotheses` lists the guesses that these
ambiguities make equally plausible; :func:`rgbsq.fitting.optim_fitter.fit_superquadric`
(``inits=``) screens them together with the batched partial-aware cost and polishes the best.

A third ambiguity is the labelling itself. The two exponents are not interchangeable: ε1 shapes
every profile through the SQ's z axis, ε2 only the cross-section normal to it. An elongated
object whose profile along its long axis differs from its section (an elliptic prism with flat
ends) has one labelling only, and a guess with the long axis on the wrong label sits in a local
minimum that no turn of the same parameters leaves.

Hypotheses:

* the prediction itself;
* its 3 axis exchanges ``R @ P`` (P a transposition of two axes, one sign flipped so that
  det = +1; scales and exponents kept on their axes): the SQ turned so that two of its axes
  trade directions. The 24 cube rotations modulo the SQ's own 180° symmetries leave 6
  assignments; the 2 cyclic ones are left out: next to the relabellings below they rarely
  win the polish, and leaving them out made no ``rgbsq eval fit`` mean worse (below);
* the prediction turned 90° about the viewing ray through its centre (near-box tops);
* its 2 cyclic relabellings (the same extents in space, another axis called z) with the
  exponents swapped, an approximation exact for ε1 = ε2; and each of them with the
  exponents of :data:`RELABEL_SHAPE_SEEDS` (a flat-ended round prism and its converse), since
  the swapped pair is only a rough guess of the new labelling's exponents;
* the prediction and its 2 swapped-exponent relabellings turned 45° about their own z, with
  a diamond section (:func:`diamond_turns`). A section with ε2 near 2 is a rhombus whose
  vertices lie on the SQ's x and y axes; a guess that fits it as a rounded box has its axes
  along the rhombus' sides instead, and the refinement does not leave that minimum: it would
  have to turn the frame by 45° and carry ε2 from below 1 to near 2 together;
* optionally extra SQs (e.g. the optimisation fitter's cheapest PCA starts).

``rgbsq eval fit`` (stacked set), the full method's unseen means mRE / mTE / mCD: 8.1° /
4.69 mm / 105.8 mm² with the 7 earlier hypotheses, 3.91 / 3.97 / 84.8 with the relabellings
added, 3.86 / 3.95 / 84.2 with the cyclic assignments then left out (13 starts screened
instead of 9), 3.46 / 3.70 / 74.5 with the diamond turns added (16 starts). The model card
has the per-pair analysis behind both changes.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from rgbsq.sq import Superquadric


def _axis_exchanges() -> list[np.ndarray]:
    """The identity and the 3 axis transpositions (3, 3), one sign fixed so that det = +1."""
    out = []
    for order in ((0, 1, 2), (0, 2, 1), (1, 0, 2), (2, 1, 0)):
        P = np.eye(3)[:, list(order)]
        if np.linalg.det(P) < 0:
            P[:, 2] *= -1.0
        out.append(P)
    return out


_EXCHANGES = _axis_exchanges()


# (ε1, ε2) tried on each relabelling besides the swapped exponents
RELABEL_SHAPE_SEEDS = ((0.2, 1.0), (1.0, 0.2))
_CYCLIC_ORDERS = ([1, 2, 0], [2, 0, 1])  # new (x, y, z) = old (y, z, x) and old (z, x, y)


def relabellings(sq: Superquadric) -> list[Superquadric]:
    """The 2 cyclic relabellings of ``sq`` (same extents in space, another axis as z) with
    swapped exponents, each followed by its :data:`RELABEL_SHAPE_SEEDS` variants (6 SQs)."""
    out = []
    for order in _CYCLIC_ORDERS:  # cyclic column orders keep det R = +1
        h = sq.replace(
            rotation=sq.rotation[:, order], scales=sq.scales[order], shapes=sq.shapes[::-1].copy()
        )
        out.append(h)
        out.extend(h.replace(shapes=np.array(seed)) for seed in RELABEL_SHAPE_SEEDS)
    return out


# (ε1, ε2) of the diamond turns: flat ends, a section close to a rhombus
DIAMOND_SHAPES = (0.2, 1.9)


def diamond_turns(sq: Superquadric) -> list[Superquadric]:
    """``sq`` and its 2 swapped-exponent relabellings, each turned 45° about its own z axis,
    with exponents :data:`DIAMOND_SHAPES` and both section half-diagonals √2 times the mean
    of a1 and a2 (a square of half-side a, turned 45°, is the rhombus of half-diagonals
    √2 a); a3 kept (3 SQs)."""
    turn = turn_about(np.array([0.0, 0.0, 1.0]), np.pi / 4)
    out = []
    for h in [sq, *relabellings(sq)[:: 1 + len(RELABEL_SHAPE_SEEDS)]]:
        half_diagonal = np.sqrt(2.0) * 0.5 * (h.scales[0] + h.scales[1])
        out.append(
            h.replace(
                rotation=h.rotation @ turn,
                scales=np.array([half_diagonal, half_diagonal, h.scales[2]]),
                shapes=np.array(DIAMOND_SHAPES),
            )
        )
    return out


def turn_about(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation (3, 3) by ``angle`` [rad] about the unit ``axis`` (3,) (Rodrigues)."""
    k = axis / np.linalg.norm(axis)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


def network_hypotheses(
    sq: Superquadric,
    viewpoint: npt.ArrayLike = (0.0, 0.0, 0.0),
    extra: Sequence[Superquadric] = (),
) -> list[Superquadric]:
    """Hypotheses (14 + len(extra)) around ``sq`` (same frame as ``viewpoint`` (3,) [m]).

    The first is ``sq`` itself; see the module docstring for the others.
    """
    R, t = sq.rotation, sq.translation
    out = [sq.replace(rotation=R @ P) for P in _EXCHANGES]
    ray = t - np.asarray(viewpoint, dtype=float)
    if np.linalg.norm(ray) > 1e-9:
        out.append(sq.replace(rotation=turn_about(ray, np.pi / 2) @ R))
    out.extend(relabellings(sq))
    out.extend(diamond_turns(sq))
    out.extend(extra)
    return out
