"""Identity swaps between same-coloured blocks, found over the whole clip and undone.

Two joints wear each fabric colour (the default suit pairs a hand with the foot of its side,
an elbow with the knee; a user's suit may pair the two hands). When the two blocks pass close
to each other the tracker may carry on with them exchanged. Frame by frame the swap is hard
to see; over the clip it is plain, because a joint's block must stay within reach of its
neighbours in the skeleton: exchanged, a hand's block hangs a leg's length from the elbow.

Every frame is labelled, by dynamic programming over the clip (Viterbi), with which pairs are
*exchanged* and which are *as tracked*, all pairs together (2**P states a frame: one pair's
swap also moves its neighbours' bones). A frame's cost in a state is how far the blocks would
stand beyond the reach of their neighbours (each bone's image length against 1.5 times its
median over the clip: foreshortening only shortens a bone, and a median is not moved by a
swap of fewer than half the frames), and every change of state costs a fixed penalty, so only
a run of frames that clearly fits better exchanged is exchanged. Frames a user corrected are
anchors: a corrected joint is never exchanged.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace

import numpy as np

from tbha_core.skeleton import BONES, INDEX, JOINTS, N_JOINTS
from tbha_core.suit import SuitLike
from tbha_core.tracker import joints_by_colour
from tbha_core.tracks import JointState, Tracks2D

log = logging.getLogger(__name__)

#: Cost of a change of state: a swap must fit clearly better over its frames to be undone.
SWITCH_COST = 3.0
#: A bone's longest plausible image length: this quantile of its tracked lengths over the
#: clip, times the margin (the median: a swap of fewer than half the frames cannot move it).
LENGTH_QUANTILE = 0.5
LENGTH_MARGIN = 1.5
_BIG = 1e9
_CHUNK = 512  # frames per block of the cost computation


@dataclass(frozen=True, slots=True)
class Swap:
    """A run of frames (``first`` .. ``last`` inclusive, indices into the tracks) in which
    joints ``a`` and ``b`` were exchanged and are put back."""

    a: int
    b: int
    first: int
    last: int

    def __str__(self) -> str:
        return f"{JOINTS[self.a]}/{JOINTS[self.b]} frames {self.first}-{self.last}"


def suit_pairs(suit: SuitLike) -> list[tuple[int, int]]:
    """The joint pairs of ``suit`` that share a fabric colour (index pairs, skeleton order)."""
    return [(INDEX[js[0]], INDEX[js[1]]) for js in joints_by_colour(suit).values() if len(js) == 2]


def repair_swaps(tracks: Tracks2D, pairs: list[tuple[int, int]]) -> tuple[Tracks2D, list[Swap]]:
    """``tracks`` with the swapped runs of each same-coloured pair put back, and the runs."""
    if not pairs or tracks.n_frames == 0:
        return tracks, []
    states = _best_states(tracks.xy, tracks.state, pairs)  # (F, pairs) bool
    xy, conf, state = tracks.xy.copy(), tracks.confidence.copy(), tracks.state.copy()
    area = None if tracks.area is None else tracks.area.copy()
    found: list[Swap] = []
    for k, (a, b) in enumerate(pairs):
        for first, last in _runs(states[:, k]):
            sl = slice(first, last + 1)
            for arr in (xy, conf, state) if area is None else (xy, conf, state, area):
                arr[sl, [a, b]] = arr[sl, [b, a]]
            found.append(Swap(a, b, first, last))
    for sw in found:
        log.info("undid an identity swap: %s", sw)
    if not found:
        return tracks, []
    return replace(tracks, xy=xy, confidence=conf, state=state, area=area), found


def _bone_limits(xy: np.ndarray) -> np.ndarray:
    """(15,) each bone's longest plausible image length (NaN when hardly ever seen)."""
    parent, child = np.array(BONES).T
    lengths = np.linalg.norm(xy[:, child] - xy[:, parent], axis=-1)  # (F, 15), NaN if missing
    out = np.full(len(BONES), np.nan)
    for k in range(len(BONES)):
        seen = lengths[:, k][np.isfinite(lengths[:, k])]
        if len(seen) >= 3:
            out[k] = LENGTH_MARGIN * float(np.quantile(seen, LENGTH_QUANTILE))
    return out


def _best_states(xy: np.ndarray, state: np.ndarray, pairs: list[tuple[int, int]]) -> np.ndarray:
    """(F, P) bool: for each frame, which pairs are best read as exchanged, over the clip.

    All pairs are labelled together (2**P states a frame), since one pair's swap also moves
    its neighbours' bones: a hand and a foot exchanged would otherwise be half explained by
    exchanging the elbow and the knee.
    """
    n, n_pairs = xy.shape[0], len(pairs)
    codes = np.arange(2**n_pairs)
    bits = (codes[:, None] >> np.arange(n_pairs)) & 1  # (S, P)
    perm = np.tile(np.arange(N_JOINTS), (len(codes), 1))  # (S, 16): where each joint reads from
    for k, (a, b) in enumerate(pairs):
        on = bits[:, k] == 1
        perm[on, a], perm[on, b] = b, a
    limits = _bone_limits(xy)
    parent, child = np.array(BONES).T
    cost = np.empty((n, len(codes)))  # (F, S): each frame's overreach in each state
    for t0 in range(0, n, _CHUNK):  # in chunks: (frames, states, bones) is large
        c = xy[t0 : t0 + _CHUNK]
        dist = np.linalg.norm(c[:, :, None, :] - c[:, None, :, :], axis=-1)  # (f, 16, 16)
        ratio = dist[:, perm[:, parent], perm[:, child]] / limits  # (f, S, 15)
        over = np.where(np.isfinite(ratio), np.maximum(ratio - 1.0, 0.0), 0.0)
        cost[t0 : t0 + _CHUNK] = np.sum(over * over, axis=2)
    # A user's correction is right as it stands: no state that moves a corrected joint.
    corrected = state == JointState.CORRECTED  # (F, 16)
    for k, (a, b) in enumerate(pairs):
        fixed = corrected[:, a] | corrected[:, b]
        cost[np.ix_(fixed, bits[:, k] == 1)] = _BIG
    switch = SWITCH_COST * np.sum(bits[:, None, :] != bits[None, :, :], axis=2)  # (S, S)
    total = cost[0] + SWITCH_COST * bits.sum(axis=1)  # the start is as tracked, unless clear
    back = np.zeros((n, len(codes)), np.int32)
    for t in range(1, n):
        via = total[:, None] + switch
        back[t] = np.argmin(via, axis=0)
        total = via[back[t], codes] + cost[t]
    path = np.zeros(n, np.int64)
    path[-1] = int(np.argmin(total))
    for t in range(n - 1, 0, -1):
        path[t - 1] = back[t, path[t]]
    return bits[path].astype(bool)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) of each run of True."""
    if not mask.any():
        return []
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1) - 1
    return list(zip(starts.tolist(), ends.tolist(), strict=True))
