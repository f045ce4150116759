"""Labelling the start frame's blocks as one body, not block by block (method.md §3).

The paper labels same-coloured blocks by simple anatomical rules (head above neck, arms above
legs, the actor's right on the image's left). In a room full of colours that is not enough: a
poster's red square is as red as the hip block. Here every joint picks one of its colour's
candidate blocks, or none, so that the whole skeleton is best explained at once (a pictorial
structure over the skeleton tree, Felzenszwalb & Huttenlocher 2005, solved exactly by dynamic
programming from the leaves to the hip):

- unary cost: how block-like the candidate is against the best of its colour (the suit
  adjacency, squareness and size score of :mod:`tbha_core.labelling`), or a fixed cost for
  "not visible";
- pairwise cost along every bone: a bone that would reach farther in the image than the
  prior proportions allow costs a lot; one whose segment does not lie on the suit (the white
  limb between two of its blocks) costs a little.

A joint labelled "not visible" does not cut its children loose: each child is then checked
against the joint's own parent, over both bones (a knee below the hip when the hip-joint block
is hidden, a neck above the hip when the chest's is). Without that, a hidden hip-joint block
let an arm and a leg of same-coloured blocks trade places at no cost, and a hidden chest let
the whole body be read upside down.

Two joints may not take one block; a clash is settled by trying the block with each joint
barred, cheapest relaxation first (best-first branch and bound), so the first labelling
without a clash is the cheapest one.
"""

from __future__ import annotations

import heapq
from collections.abc import Mapping, Sequence

import numpy as np

from tbha_core.blocks import Block
from tbha_core.skeleton import INDEX, JOINTS, PARENT, prior_bone_lengths, rest_pose

#: Prior bone lengths as a share of the torso (hip to neck), for 2D reach checks.
_PRIOR = prior_bone_lengths(1.0)
_TORSO = float(np.linalg.norm(rest_pose(1.0)[INDEX["neck"]] - rest_pose(1.0)[INDEX["hip"]]))
#: A bone may look at most this much longer in the image than the prior says (the actor's
#: proportions, the torso leaning away from the camera), plus the blocks' offsets from the
#: joint centres (REACH_BLOCKS block widths).
REACH = 1.5
REACH_BLOCKS = 2.5
#: Cost of "this joint's block is not visible", against a candidate as good as its colour's
#: best (cost 0) and one a hundred times weaker (cost ~4.6).
MISSING = 4.0
#: Cost of a bone over its reach, and per unit of excess.
OVER_REACH = 6.0
#: Cost of a bone's segment lying entirely off the suit.
OFF_SUIT = 2.5
#: Cost of a bone pointing the wrong way for an upright actor (the paper's first-frame rule:
#: neck above chest above hip, knees and feet below the hips, shoulders and hips level with
#: their parents), at its worst (pointing straight the wrong way); the arms may point
#: anywhere.
UPRIGHT = 6.0
_UP_BONES = {INDEX["chest"]: -1.0, INDEX["neck"]: -1.0}
_DOWN_BONES = {INDEX[j]: 1.0 for j in ("r_knee", "r_foot", "l_knee", "l_foot")}
#: Shoulders and hips sit beside the neck and the hip, within about 35 degrees of level.
_LEVEL_BONES = {INDEX[j] for j in ("r_shoulder", "l_shoulder", "r_hip", "l_hip")}
_LEVEL_SLACK = 0.6
#: Cost of a block whose parent joint is not visible: nothing checks it, so a joint whose
#: bone can be checked is preferred for a block two joints both want.
UNCHECKED = 1.5
#: A cap on the candidates per joint (the strongest of the colour).
MAX_CANDIDATES = 8
#: A cap on the relaxations the clash search solves (each is one pass over the tree).
MAX_RELAXATIONS = 256


def label_body(
    joints_by_colour: Mapping[str, tuple[str, ...]],
    candidates: Mapping[str, Sequence[tuple[Block, float]]],
    on_suit: np.ndarray,
    scale: float,
    block: float,
    skip: Sequence[str] = (),
) -> dict[int, Block]:
    """Joint index -> chosen block, for every joint that is labelled (the others: missing).

    ``candidates`` maps each colour to ``(block, score)`` pairs, best first; ``on_suit`` is a
    mask (uint8/bool, image-sized) of pixels that belong to the suit (white or a block);
    ``scale`` is the image length of the prior torso (pixels per torso); ``block`` the typical
    block side; ``skip`` joints left to another step (the head, found by its own search).
    """
    colour_of = {j: name for name, js in joints_by_colour.items() for j in js}
    joints = [
        INDEX[j] for j in JOINTS if j in colour_of and j not in skip and colour_of[j] in candidates
    ]
    cands: dict[int, list[Block]] = {}
    unary: dict[int, np.ndarray] = {}
    for j in joints:
        lst = list(candidates[colour_of[JOINTS[j]]])[:MAX_CANDIDATES]
        cands[j] = [b for b, _ in lst]
        scores = np.array([max(s, 1e-9) for _, s in lst])
        best = scores.max() if scores.size else 1.0
        unary[j] = np.append(np.minimum(-np.log(scores / best), 8.0), MISSING)
    model = _Model(joints, cands, unary, on_suit, scale, block)
    return model.solve()


class _Model:
    def __init__(
        self,
        joints: list[int],
        cands: dict[int, list[Block]],
        unary: dict[int, np.ndarray],
        on_suit: np.ndarray,
        scale: float,
        block: float,
    ) -> None:
        self.joints = joints
        self.cands = cands
        self.unary = unary
        self.on_suit = on_suit
        self.scale = scale
        self.block = block
        present = set(joints)
        self.children: dict[int, list[int]] = {j: [] for j in joints}
        self.roots: list[int] = []
        #: each joint's parent in the model (its nearest present ancestor)
        self.up: dict[int, int] = {}
        for j in joints:
            p = self._parent(j, present)
            if p < 0:
                self.roots.append(j)
            else:
                self.children[p].append(j)
                self.up[j] = p
        self.pair = {j: self._pair_costs(p, j) for j, p in self.up.items()}
        #: child -> (grandparent candidate + missing, child candidate + missing) costs, for
        #: when the child's parent is labelled missing
        self.skip: dict[int, np.ndarray] = {}
        for j, p in self.up.items():
            if p in self.up:
                skip = self._pair_costs(self.up[p], j, one_bone=False)
                skip[:-1, :-1] += UNCHECKED  # its own bone is still unchecked
                self.skip[j] = skip

    @staticmethod
    def _parent(j: int, present: set[int]) -> int:
        p = PARENT[j]
        while p >= 0 and p not in present:
            p = PARENT[p]
        return p

    def _pair_costs(self, p: int, j: int, one_bone: bool = True) -> np.ndarray:
        """(n_p + 1, n_j + 1) cost of every (ancestor candidate, child candidate), over the
        bones from ``p`` down to ``j``; the last row and column are "missing": a missing child
        costs nothing here, a child of a missing ancestor :data:`UNCHECKED`. Across two bones
        (``one_bone`` false) only the reach and the up-down sense are checked: a bent limb
        leaves the suit between its ends, and a shoulder is level with the neck, not the chest."""
        length = 0.0
        a = j
        while a != p:
            length += float(_PRIOR[a])
            a = PARENT[a]
        reach = REACH * length / _TORSO * self.scale + REACH_BLOCKS * self.block
        cp, cj = self.cands[p], self.cands[j]
        sense = _UP_BONES.get(j, _DOWN_BONES.get(j, 0.0))  # image y grows downwards
        level = one_bone and j in _LEVEL_BONES
        out = np.zeros((len(cp) + 1, len(cj) + 1))
        out[-1, :-1] = UNCHECKED
        for u, bp in enumerate(cp):
            for v, bj in enumerate(cj):
                d = float(np.hypot(bj.centre[0] - bp.centre[0], bj.centre[1] - bp.centre[1]))
                cost = 0.0
                if d > reach:
                    cost += OVER_REACH + OVER_REACH * (d / reach - 1.0)
                if one_bone:
                    cost += OFF_SUIT * (1.0 - self._suit_share(bp.centre, bj.centre))
                if sense and d > 0:
                    wrong = -sense * (bj.centre[1] - bp.centre[1]) / d  # 1: straight wrong
                    cost += UPRIGHT * max(0.0, wrong)
                elif level and d > 1.5 * self.block:
                    tilt = abs(bj.centre[1] - bp.centre[1]) / d
                    cost += UPRIGHT * max(0.0, tilt - _LEVEL_SLACK) / (1.0 - _LEVEL_SLACK)
                out[u, v] = cost
        return out

    def _suit_share(self, a: tuple[float, float], b: tuple[float, float]) -> float:
        """Share of the segment between two blocks (their own area left out) on the suit."""
        d = float(np.hypot(b[0] - a[0], b[1] - a[1]))
        if d <= 1.5 * self.block:
            return 1.0
        lo = 0.7 * self.block / d
        t = np.linspace(lo, 1.0 - lo, 9)
        x = np.clip(np.round(a[0] + t * (b[0] - a[0])).astype(int), 0, self.on_suit.shape[1] - 1)
        y = np.clip(np.round(a[1] + t * (b[1] - a[1])).astype(int), 0, self.on_suit.shape[0] - 1)
        return float(np.count_nonzero(self.on_suit[y, x])) / t.size

    # -- exact minimisation over the tree ----------------------------------------------------
    def _best(self, barred: frozenset[tuple[int, int]]) -> tuple[float, dict[int, int]]:
        """The cheapest labelling with the ``barred`` (joint, candidate) pairs left out, clashes
        allowed: one pass from the leaves up, one back down."""
        msg: dict[int, np.ndarray] = {}  # child -> cost over its parent's states
        arg: dict[int, np.ndarray] = {}
        total: dict[int, np.ndarray] = {}
        skip_msg: dict[int, np.ndarray] = {}  # child -> cost over its grandparent's states
        skip_arg: dict[int, np.ndarray] = {}
        for j in reversed(self._order()):
            own = self.unary[j].copy()
            for b in range(len(own) - 1):
                if (j, b) in barred:
                    own[b] = np.inf
            for c in self.children[j]:
                own = own + msg[c]
            total[j] = own
            if j in self.skip:
                m = self.skip[j] + own[None, :]
                skip_arg[j] = np.argmin(m, axis=1)
                skip_msg[j] = m[np.arange(m.shape[0]), skip_arg[j]]
            if j in self.pair:
                m = self.pair[j] + own[None, :]
                # j missing: its children hang from j's parent instead (see the module text)
                kids = [c for c in self.children[j] if c in skip_msg]
                if kids:
                    m[:, -1] -= sum(msg[c][-1] for c in kids)
                    m[:, -1] += sum(skip_msg[c] for c in kids)
                arg[j] = np.argmin(m, axis=1)
                msg[j] = m[np.arange(m.shape[0]), arg[j]]
        choice: dict[int, int] = {}
        cost = 0.0
        for r in self.roots:
            choice[r] = int(np.argmin(total[r]))
            cost += float(total[r][choice[r]])
        for j in self._order():
            missing = choice[j] == len(self.cands[j])
            for c in self.children[j]:
                if missing and c in skip_arg and j in self.up:
                    choice[c] = int(skip_arg[c][choice[self.up[j]]])
                else:
                    choice[c] = int(arg[c][choice[j]])
        return cost, choice

    def _order(self) -> list[int]:
        """Joints parents-first."""
        out: list[int] = []
        stack = list(reversed(self.roots))
        while stack:
            j = stack.pop()
            out.append(j)
            stack.extend(reversed(self.children[j]))
        return out

    def _clash(self, choice: dict[int, int]) -> tuple[tuple[int, int], tuple[int, int]] | None:
        seen: dict[int, tuple[int, int]] = {}
        for j, b in choice.items():
            if b >= len(self.cands[j]):
                continue
            key = id(self.cands[j][b])
            if key in seen:
                return seen[key], (j, b)
            seen[key] = (j, b)
        return None

    def solve(self) -> dict[int, Block]:
        if not self.joints:
            return {}
        # best-first: every relaxation costs no more than any labelling it contains, so the
        # first one popped without a clash is the cheapest labelling
        best_cost, best_choice = np.inf, None
        heap: list[tuple[float, int, frozenset[tuple[int, int]], dict[int, int]]] = []
        cost, choice = self._best(frozenset())
        heapq.heappush(heap, (cost, 0, frozenset(), choice))
        solved = 1
        while heap:
            cost, _, barred, choice = heapq.heappop(heap)
            if cost >= best_cost:
                break
            clash = self._clash(choice)
            if clash is None:
                best_cost, best_choice = cost, choice
                break
            for bar in clash:
                if solved >= MAX_RELAXATIONS:
                    break
                sub = barred | {bar}
                c2, ch2 = self._best(sub)
                solved += 1
                if np.isfinite(c2):
                    heapq.heappush(heap, (c2, solved, sub, ch2))
                if self._clash(ch2) is None and c2 < best_cost:
                    best_cost, best_choice = c2, ch2  # a fallback should the cap be reached
        if best_choice is None:
            return {}
        return {j: self.cands[j][b] for j, b in best_choice.items() if b < len(self.cands[j])}


def torso_scale(xy: np.ndarray) -> float | None:
    """Pixels per prior torso from labelled hip and neck, or None."""
    neck, hip = xy[INDEX["neck"]], xy[INDEX["hip"]]
    if not (np.isfinite(neck).all() and np.isfinite(hip).all()):
        return None
    d = float(np.hypot(*(neck - hip)))
    return d if d > 0 else None


__all__ = ["label_body", "torso_scale"]
