"""Bones do not stretch (ours): a tracked block too far from its neighbours is something else.

The tracker follows each block near its prediction. A block of a suit colour in the room (a
small square on a poster, a cushion's corner) that a fast hand passes over can hold the
hand's track while the hand moves on: the candidate sits where the hand was predicted, it is
block-sized and alone, and nothing looks again. Nothing in a block's own image says it is the
wrong one, but its distance from the blocks it is sewn next to does. A forearm's two blocks
stay within about its length of each other in every view.

:class:`BoneTether` learns each bone's longest recent image length, from the blocks tracked at
both its ends, and says which joints to drop where a bone reaches well beyond it. Each bone
may reach ``reach`` times the longer of that length and ``floor`` of the prior's full length
(so that a bone seen end-on for a while may still swing across the view), plus ``blocks``
block sides (the blocks sit off the joints, toward the camera or not). The prior's lengths
come from the skeleton's proportions scaled by the torso's longest recent length (hip block
to neck block); a bone never seen with both its blocks has the prior's whole length. The
learned lengths grow by ``grow`` a frame at most, so that a block held by a thing in the room
does not take its bone's limit along as the body moves away from it.

Measured by this class on the true block positions of the 86 rendered cases (the 38 and the
48 probes, blocks over half hidden left out): no bone reaches more than 0.92 of its limit at
the defaults (a foot of the CMU walk toward the camera, near its end).

Where a bone is too long, a block that stood still while the body moved away from it
(:func:`left_behind`) is dropped first: a thing in the room does that, and a joint's block
cannot. Then a block just re-found (lost before this frame); then the joint that breaks the
most bones, and between equals a child before its parent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tbha_core.skeleton import BONES, INDEX, N_JOINTS, PARENT, prior_bone_lengths, rest_pose

_PARENT_OF = np.array([p for p, _ in BONES])
_CHILD_OF = np.array([c for _, c in BONES])
_HIP, _NECK = INDEX["hip"], INDEX["neck"]
_TORSO = (_HIP, INDEX["chest"], _NECK)
_REST = rest_pose(1.0)
#: Each bone's prior length as a share of the torso's (hip to neck), in the order of BONES.
_BONE_RATIO = (prior_bone_lengths(1.0) / float(np.linalg.norm(_REST[_NECK] - _REST[_HIP])))[
    _CHILD_OF
]


def _depths() -> np.ndarray:
    out = np.zeros(N_JOINTS, dtype=int)
    for j in range(N_JOINTS):
        a = j
        while PARENT[a] >= 0:
            out[j] += 1
            a = PARENT[a]
    return out


_DEPTH = _depths()


@dataclass(frozen=True, slots=True)
class TetherSettings:
    """reach, floor, blocks: the limit of a bone's image length (see the module's note);
    decay: how much of its longest length a bone keeps per frame it is not seen that long;
    grow: how much longer (a share) its longest length may become in one frame."""

    reach: float = 1.4
    floor: float = 0.75
    blocks: float = 1.5
    decay: float = 0.997
    grow: float = 0.05


class BoneTether:
    """Each bone's recent image length, learned from the tracked blocks (internal state of
    one tracking run)."""

    def __init__(
        self, xy: np.ndarray, block_px: float, settings: TetherSettings = TetherSettings()
    ):
        self.settings = settings
        self.block_px = float(block_px)
        self.torso = math.nan
        # each bone's longest recent length, in the order of skeleton.BONES; the start
        # frame's lengths are taken as they are (its labels are the user's)
        xy = np.asarray(xy, dtype=float)
        self._torso_from(xy)
        self._longest = np.hypot(*(xy[_CHILD_OF] - xy[_PARENT_OF]).T)
        self._refresh()

    def _refresh(self) -> None:
        """Each bone's length to measure against, and its limit: the longest recent length,
        and at least ``floor`` of the prior's; the prior's for a bone not seen."""
        s = self.settings
        torso = self.torso if math.isfinite(self.torso) else 12.0 * self.block_px
        prior = _BONE_RATIO * torso
        longest = self._longest
        self._base = np.where(np.isnan(longest), prior, np.fmax(longest, s.floor * prior))
        self._limit = s.reach * self._base + s.blocks * self.block_px

    def limits(self) -> np.ndarray:
        """(16,) the longest image length each bone (by its child joint) may have, pixels;
        NaN for the root."""
        out = np.full(N_JOINTS, np.nan)
        out[_CHILD_OF] = self._limit
        return out

    def stretched(self, xy: np.ndarray) -> np.ndarray:
        """(15,) bool, in the order of ``skeleton.BONES``: the bones of this frame's ``xy``
        (16, 2), NaN where not found, that reach beyond their limits."""
        lengths = np.hypot(*(xy[_CHILD_OF] - xy[_PARENT_OF]).T)
        return lengths > self._limit  # NaN lengths compare False

    def overreach(self, xy: np.ndarray, reacquired: np.ndarray, still: np.ndarray) -> list[int]:
        """The joints to drop from this frame's ``xy`` (16, 2), NaN where not found, so that no
        bone with both ends left reaches beyond its limit. ``reacquired`` (16,) bool: found
        this frame after being lost; ``still`` (16,) bool: the block stood still while the
        body moved away from it (:func:`left_behind`)."""
        return self.resolve(self.stretched(xy), reacquired, still)

    @staticmethod
    def resolve(over: np.ndarray, reacquired: np.ndarray, still: np.ndarray) -> list[int]:
        """The joints to drop for the :meth:`stretched` bones ``over`` (see :meth:`overreach`)."""
        bad = [(int(_PARENT_OF[b]), int(_CHILD_OF[b])) for b in np.flatnonzero(over)]
        dropped: list[int] = []
        while bad:
            count = np.zeros(N_JOINTS, dtype=int)
            for p, c in bad:
                count[p] += 1
                count[c] += 1
            worst = max(
                {j for bone in bad for j in bone},
                key=lambda j: (bool(still[j]), bool(reacquired[j]), count[j], _DEPTH[j]),
            )
            dropped.append(worst)
            bad = [bone for bone in bad if worst not in bone]
        return dropped

    def learn(self, xy: np.ndarray, sure: np.ndarray | None = None) -> None:
        """Take in a frame's tracked blocks (after :meth:`overreach`'s joints were dropped);
        ``sure`` (16,) bool, if given: the blocks found whole and alone, the only ones a
        bone's length is learned from. A bone's longest length grows by ``grow`` a frame at
        most: a block held by a thing in the room stretches its bone by as much as the body
        moves each frame, and would otherwise take its limit along; cut out of a poster of
        its colour, it is not sure."""
        s = self.settings
        lengths = np.hypot(*(xy[_CHILD_OF] - xy[_PARENT_OF]).T)
        if sure is not None:
            lengths[~(sure[_CHILD_OF] & sure[_PARENT_OF])] = np.nan
        # np.minimum keeps a NaN length, np.fmax then keeps the decayed old one there
        grown = np.minimum(lengths, (1.0 + s.grow) * self._base)
        self._longest = np.fmax(grown, s.decay * self._longest)
        self._torso_from(xy)
        self._refresh()

    def _torso_from(self, xy: np.ndarray) -> None:
        """The torso's longest recent length (hip block to neck block), grown the same way."""
        s = self.settings
        torso = math.hypot(xy[_NECK, 0] - xy[_HIP, 0], xy[_NECK, 1] - xy[_HIP, 1])
        old = self.torso
        if not math.isfinite(old):
            self.torso = torso
        elif math.isfinite(torso):
            self.torso = max(min(torso, (1.0 + s.grow) * old), s.decay * old)
        else:
            self.torso = s.decay * old


def left_behind(xy: np.ndarray, past: np.ndarray, still: np.ndarray, block_px: float) -> np.ndarray:
    """(16,) bool: the ``still`` blocks that the body has moved away from: a bone's other end,
    or the torso (a hip, chest or neck block), moved by more than a block's side since
    ``past`` (16, 2), some frames back. A boxer's guard stands still with the body; a square
    on a poster stays behind when the hand moves on."""
    shift = np.hypot(*(np.asarray(xy) - np.asarray(past)).T)
    moved = shift > block_px  # NaN (not found then or now) compares False
    away = np.zeros(N_JOINTS, dtype=bool)
    away[_PARENT_OF] |= moved[_CHILD_OF]
    away[_CHILD_OF] |= moved[_PARENT_OF]
    away |= bool(moved[list(_TORSO)].any())
    return np.asarray(still, dtype=bool) & away
