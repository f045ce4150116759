"""The tracker's per-frame state (method.md §3): one instance follows every block of a clip.

:class:`Tracker` holds each joint's position, velocity, block size and colour model and, for a
new frame, finds each block near its prediction: first in a small window around its last
region, as far beyond it as the block has lately been mispredicted, then, for a joint whose
block is not found whole there, in the full window where the candidates that no joint took
in the first stage are given out by an assignment; a lost block is searched within reach of
its tracked ancestor, shrunk first when that window is large (a limb's block lost for long,
on every second frame only). Last, a block that would stretch a bone far beyond its recent
length is dropped, and its place is a thing in the room for a while (:mod:`tbha_core.tether`).
:mod:`tbha_core.tracking` runs it over a clip.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import cv2
import numpy as np
from scipy.optimize import linear_sum_assignment

from tbha_core.blocks import Block, find_blocks, local_block, split_blocks
from tbha_core.colour import (
    BLACK,
    ColourModel,
    adapt,
    linear_forms,
    membership_bgr,
    membership_windows,
    models_from_colours,
)
from tbha_core.labelling import FirstFrame
from tbha_core.room import Room
from tbha_core.skeleton import (
    BONES,
    INDEX,
    JOINTS,
    N_JOINTS,
    PARENT,
    prior_bone_lengths,
    rest_pose,
)
from tbha_core.suit import SuitLike
from tbha_core.tether import BoneTether, left_behind

if TYPE_CHECKING:
    from tbha_core.tracking import TrackerOptions

_CHILD = np.array([c for _, c in BONES])
_PRIOR = prior_bone_lengths(1.0)
_NECK, _HIP = INDEX["neck"], INDEX["hip"]
_TORSO_BLOCKS = (INDEX["chest"], INDEX["hip"], INDEX["neck"])
_CHEST = INDEX["chest"]
#: +1 for the shoulders, -1 for the hip joints: which end of the torso's axis each lies
#: toward, and the share of the axis that parts them (see Tracker._on_its_side)
_SPINE_SIDE = np.zeros(N_JOINTS, dtype=int)
_SPINE_SIDE[[INDEX["r_shoulder"], INDEX["l_shoulder"]]] = 1
_SPINE_SIDE[[INDEX["r_hip"], INDEX["l_hip"]]] = -1
_SPINE_SPLIT = 0.6
#: Without the torso's axis, a shoulder's block lies within this many of its block sides of
#: the head's block (over the 98 rendered cases' true blocks, 6.5 torso-block sides at most;
#: a shoulder re-found on its hip joint's block with the back turned and the torso lost lay
#: 12.9 of its own from it, the true shoulders re-found there 4.4 and 5.1).
_HEAD_REACH = 9.0
_HEAD = INDEX["head"]
#: the hip's children (chest and the hip joints): the hip, with no parent, is held by them
_HIP_CHILDREN = tuple(c for p, c in BONES if p == _HIP)
_PRIOR_TORSO = float(np.linalg.norm(rest_pose(1.0)[_NECK] - rest_pose(1.0)[_HIP]))
#: After this many frames lost, a block is looked for within reach of its tracked ancestor.
_STALE = 5
#: A limb's block lost for more than this many frames (hidden behind the body, turned away)
#: is looked for on one frame in ``_RESTING_EVERY``, the joints taking turns: its search is
#: the widest of all, and it is taken back at most a frame late. The torso's blocks are
#: looked for on every frame: coming back late after a turn, they cost more in 3D (a full
#: turn 35 -> 57 mm) than their search.
_RESTING = 10
_RESTING_EVERY = 2
_RESTS = np.ones(N_JOINTS, dtype=bool)
_RESTS[
    [INDEX[j] for j in ("hip", "chest", "neck", "r_shoulder", "l_shoulder", "r_hip", "l_hip")]
] = False
#: A candidate more than this many times a block's side is not one block.
_OVERSIZE = 2.2
#: A candidate more than this many times a block's side is cut apart where it can be.
_SPLIT = 1.4
#: A search window over this many block areas is searched on every second pixel first.
_COARSE_AREA = 64
#: A lost block is taken back only at about its own size (area ratio to the last size): a
#: sliver or a patch of skin of a similar colour is not it (a face for the orange hand).
_REACQUIRE_AREA = (0.3, 3.0)
#: The joints whose block may be taken back smaller by its elongation (the lower bound above
#: divided by the candidate's aspect) while its size was never measured on the block seen
#: whole: a hip-joint block is seen at a slant through a whole clip filmed from 60° to the
#: side (a quarter of its area at an aspect of 3-4: a square keeps its side and loses its
#: width), and then the suit's typical size is not its size. Not once it was seen whole,
#: nor for the limbs' blocks: at a slant there, they are the edge of a block turning away,
#: whose centre misleads more than it tells (allowed to hip joints seen whole, a full turn
#: read 44 -> 65 mm; allowed to every joint, punches and kicks 5-14 mm worse).
_SLANTS = np.zeros(N_JOINTS, dtype=bool)
_SLANTS[[INDEX[j] for j in ("r_hip", "l_hip")]] = True
#: Weight of the distance from where a long-lost joint was last seen, against that from the
#: ancestor it is searched round, in the assignment of re-found blocks.
_LAST_SEEN = 0.5
#: Confidence of a block cut out of a larger same-coloured region.
_MERGED_CONFIDENCE = 0.3
_PARENT_OF_CHILD = np.array([p for p, _ in BONES])
#: The prediction error a joint starts with (pixels), the weight of each new frame's in the
#: running mean, and how many of them a small window reaches beyond its block's last extent.
_MISS0, _MISS_RATE, _MISS_REACH = 2.0, 0.3, 1.2
#: A block dropped for a bone it stretched (:mod:`tbha_core.tether`) is a thing in the room
#: while it stays where it was, for this many frames.
_DROPPED_FRAMES = 30
#: how near its prediction (in block sides) a joint lost a moment ago may be re-found on the
#: room (tbha_core.room)
_ROOM_NEAR = 2.0
#: A block that moved less than this (pixels) on each of this many frames running stands still.
_STILL_PX, _STILL_FRAMES = 0.5, 3


def joints_by_colour(suit: SuitLike) -> dict[str, tuple[str, ...]]:
    """Colour name -> the joints wearing it, in skeleton order."""
    out: dict[str, list[str]] = {}
    for j in JOINTS:
        out.setdefault(suit.joints[j], []).append(j)
    return {k: tuple(v) for k, v in out.items()}


def initial_models(suit: SuitLike, tolerance: float = 1.0) -> dict[str, ColourModel]:
    models = models_from_colours(suit.colours)
    return {k: (m.widened(tolerance) if tolerance != 1.0 else m) for k, m in models.items()}


class Tracker:
    """Per-frame state of the block tracker (internal; one instance per run)."""

    def __init__(
        self, suit: SuitLike, first: FirstFrame, options: TrackerOptions, size: tuple[int, int]
    ):
        self.options = options
        self.by_colour = joints_by_colour(suit)
        self.colour_idx = {c: tuple(INDEX[j] for j in js) for c, js in self.by_colour.items()}
        self.width, self.height = size
        self.models = dict(first.models)
        self.anchors = dict(first.models)
        self.nominal = initial_models(suit, options.tolerance)
        self.gains = first.gains
        self.white_level = first.white_level
        self.block = max(first.block_size, 3.0)
        self.pos = np.array(first.xy, dtype=float)
        self.vel = np.zeros((N_JOINTS, 2))
        #: Each joint's recent prediction error (pixels, a running mean over steady frames):
        #: how far its small window must reach beyond its block.
        self.miss = np.full(N_JOINTS, _MISS0)
        self.size = np.where(np.isfinite(first.sizes), first.sizes, self.block)
        #: The area (pixels) of each block accepted in the last frame, NaN where none was.
        self.last_area = np.full(N_JOINTS, np.nan)
        # How far each block's last region reached left, up, right and down of its centre.
        self.extent = np.full((N_JOINTS, 4), np.nan)
        self.lost = np.where(np.all(np.isfinite(self.pos), axis=1), 0, 1000).astype(int)
        #: how many frames running each block has moved less than _STILL_PX
        self.still = np.zeros(N_JOINTS, dtype=int)
        #: whether each joint's block size was measured on its own block, seen about whole
        self.measured = np.all(np.isfinite(self.pos), axis=1)
        #: whether each joint has been labelled or found: one never found may be re-found on
        #: the room (its block may have been the start frame's, unlabelled, in the room's)
        self.seen = np.all(np.isfinite(self.pos), axis=1)
        self.n_steps = 0
        self.bone_px = self._bone_px(self.pos, np.full(N_JOINTS, np.nan))
        self.min_px = max(4, int(round(6 * (self.height / 720.0) ** 2)))
        self._forms: dict[str, np.ndarray] = {}  # each colour's linear_forms, until it adapts
        # The start frame's candidates that no joint took (none near a label, the user's own
        # included): things of a suit colour in the room, the camera assumed still. A
        # candidate where one of them was is that thing.
        labelled = np.asarray(first.xy)[np.isfinite(first.xy).all(axis=1)]
        self.static = {
            colour: [
                b
                for b in first.candidates.get(colour, ())
                if not len(labelled)
                or np.min(np.hypot(*(labelled - np.asarray(b.centre)).T)) > 2.0 * self.block
            ]
            for colour in self.colour_idx
        }
        # each one's (x, y, position tolerance, area), for the per-candidate test
        self._static_keys = {
            colour: [_static_key(b) for b in blocks] for colour, blocks in self.static.items()
        }
        # the step until which each of them counts: the start frame's for ever, the blocks
        # dropped for a bone they stretched for a while
        self._static_until = {colour: [math.inf] * len(b) for colour, b in self.static.items()}
        self._next_expiry = math.inf  # the first step at whose end one of them runs out
        self.colour_of = {j: c for c, idx in self.colour_idx.items() for j in idx}
        self.tether = BoneTether(self.pos, self.block)
        # the last _STILL_FRAMES frames' blocks, frame n at n % _STILL_FRAMES (NaN: none yet)
        self._recent = np.full((_STILL_FRAMES, N_JOINTS, 2), np.nan)
        self._taken: dict[int, Block] = {}  # this frame's accepted blocks
        self.room: Room | None = None  # the start frame's colours off the suit (see_room)

    @staticmethod
    def _bone_px(xy: np.ndarray, old: np.ndarray) -> np.ndarray:
        """Longest recent 2D length of every bone (decaying), pixels; NaN until seen."""
        d = np.hypot(*(xy[_CHILD] - xy[_PARENT_OF_CHILD]).T)
        out = old.copy()
        seen = np.isfinite(d)
        prev = out[_CHILD]
        upd = np.where(np.isfinite(prev), np.maximum(d, 0.9 * prev), d)
        prev[seen] = upd[seen]
        out[_CHILD] = prev
        return out

    def see_room(self, image: np.ndarray) -> None:
        """Take in the start frame's colours away from the blocks at the joints' positions
        (:mod:`tbha_core.room`): no lost joint is re-found on them."""
        unlabelled: dict[str, list[tuple[int, int, int, int]]] = {}
        for j in np.flatnonzero(~np.isfinite(self.pos).all(axis=1)):
            win = self._reach_window(int(j))
            unlabelled.setdefault(self.colour_of[int(j)], []).append(
                win if win is not None else (0, 0, self.width, self.height)
            )
        self.room = Room(
            image,
            self.models,
            self.gains,
            self.white_level,
            self.pos,
            self.size,
            self.block,
            unlabelled,
        )

    def seed(self, xy: Mapping[int, tuple[float, float]]) -> None:
        """Put joints where the user says they are (a correction)."""
        for j, p in xy.items():
            self.pos[j] = p
            self.vel[j] = 0.0
            self.lost[j] = 0
            self.seen[j] = True

    # -- one frame ---------------------------------------------------------------------
    def step(self, image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Track one frame; returns xy (16, 2) with NaN for missing and confidence (16,).
        The blocks' areas are left in :attr:`last_area`."""
        self.last_area = np.full(N_JOINTS, np.nan)
        if self.options.method == "paper":
            return self._step_paper(image)
        xy = np.full((N_JOINTS, 2), np.nan)
        conf = np.zeros(N_JOINTS)
        pred = self.pos + self.vel
        self.n_steps += 1
        self._taken = {}
        self._forget_dropped()
        # Each colour's joints looked for this frame (a long-lost one rests on most frames).
        resting = (
            _RESTS
            & (self.lost > _RESTING)
            & ((np.arange(N_JOINTS) + self.n_steps) % _RESTING_EVERY != 0)
        )
        live = {c: tuple(j for j in idx if not resting[j]) for c, idx in self.colour_idx.items()}
        # Two stages. First a small window around each steadily tracked block's prediction;
        # a block that sits well inside its window, alone there and of its size, and in no
        # other same-coloured joint's window, is done (the usual case: 94 % of the colours
        # have all their blocks done, with a third of the pixels). Every other joint is
        # searched again in its full window, where the assignment and the distractor rules
        # decide among the candidates that are not a block already done; both stages give
        # the same centre for a block found whole.
        near = self._near_windows(pred)
        small = {c: [j for j in idx if near[j] is not None] for c, idx in live.items()}
        rects1 = {c: _merge_rects([w for j in js if (w := near[j])]) for c, js in small.items()}
        found = self._search(image, {c: rs for c, rs in rects1.items() if rs}, pred)
        rest: dict[str, tuple[int, ...]] = {}
        done: dict[str, list[Block]] = {}
        owns: dict[str, dict[int, Block]] = {}
        for colour, idx in live.items():
            own = owns[colour] = self._settled(small[colour], near, found.get(colour, []))
            for j, blk in own.items():
                self._accept(j, blk, xy, conf)
            left = tuple(j for j in idx if j not in own)
            if left:
                rest[colour], done[colour] = left, list(own.values())
        if rest:
            # a block that is only another colour's fringe is not taken (see _fringe)
            settled = [(c, b) for c, own in owns.items() if c != BLACK for b in own.values()]
            others = {c: [b for k, b in settled if k != c] for c in rest}
            windows = self._windows(pred)
            wins = {c: [windows[j] for j in idx] for c, idx in rest.items()}
            rects = {c: _merge_rects([w for w in ws if w is not None]) for c, ws in wins.items()}
            picked: list[tuple[str, int, Block]] = []
            for colour, blocks in self._search(image, rects, pred).items():
                blocks = [
                    b
                    for b in blocks
                    if not _inside_any(b.centre, done[colour]) and not _fringe(b, others[colour])
                ]
                if blocks:
                    got = self._assign(colour, rest[colour], pred, wins[colour], blocks, xy)
                    picked += [(colour, j, b) for j, b in got]
            # and none of the blocks given out here is another's fringe either
            settled += [(c, b) for c, _, b in picked if c != BLACK]
            for colour, j, blk in picked:
                if not _fringe(blk, [b for k, b in settled if k != colour]):
                    self._accept(j, blk, xy, conf)
        self._drop_overreach(xy, conf)
        self._update(xy, pred)
        return xy, conf

    def _drop_overreach(self, xy: np.ndarray, conf: np.ndarray) -> None:
        """Leave out the joints whose blocks stretch a bone (:mod:`tbha_core.tether`); the
        dropped block's place is a thing in the room for a while, so the joint looks on."""
        past = self._recent[self.n_steps % _STILL_FRAMES]  # _STILL_FRAMES frames back
        over = self.tether.stretched(xy)
        if over.any():
            found = np.isfinite(xy).all(axis=1)
            with np.errstate(invalid="ignore"):
                moved = np.hypot(*(xy - self.pos).T)
            still = found & (self.lost == 0) & (moved < _STILL_PX)
            still = left_behind(xy, past, still & (self.still >= _STILL_FRAMES), self.block)
            for j in self.tether.resolve(over, found & (self.lost > 0), still):
                blk = self._taken.get(j)
                if blk is not None:
                    colour = self.colour_of[j]
                    self.static[colour].append(blk)
                    self._static_keys[colour].append(_static_key(blk))
                    self._static_until[colour].append(self.n_steps + _DROPPED_FRAMES)
                    self._next_expiry = min(self._next_expiry, self.n_steps + _DROPPED_FRAMES)
                xy[j] = np.nan
                conf[j] = 0.0
                self.last_area[j] = np.nan
        # a block cut out of a larger region of its colour does not teach a bone's length
        whole = np.array([not (b := self._taken.get(j)) or not b.merged for j in range(N_JOINTS)])
        self.tether.learn(xy, whole)
        past[...] = xy

    def _forget_dropped(self) -> None:
        """Stop treating dropped blocks' places as things once their time is up."""
        if self.n_steps <= self._next_expiry:
            return
        for colour, until in self._static_until.items():
            keep = [i for i, u in enumerate(until) if u >= self.n_steps]
            if len(keep) < len(until):
                self.static[colour] = [self.static[colour][i] for i in keep]
                self._static_keys[colour] = [self._static_keys[colour][i] for i in keep]
                self._static_until[colour] = [until[i] for i in keep]
        ends = [u for until in self._static_until.values() for u in until if u < math.inf]
        self._next_expiry = min(ends, default=math.inf)

    def _search(
        self,
        image: np.ndarray,
        rects: Mapping[str, list[tuple[int, int, int, int]]],
        pred: np.ndarray,
    ) -> dict[str, list[Block]]:
        """Candidate blocks of each colour in its rectangles. The fabric colours' memberships
        are computed in one batch (tbha_core.colour.membership_windows)."""
        shrunk = self._shrunk(image, rects)
        rects = {c: self._coarse_first(image, c, rs, shrunk) for c, rs in rects.items()}
        jobs = [
            (rect, self._colour_forms(colour))
            for colour, rs in rects.items()
            if not self.models[colour].dark
            for rect in rs
        ]
        batch = iter(membership_windows(image, jobs) if jobs else ())
        out = {}
        for colour, rs in rects.items():
            model = self.models[colour]
            weights = [
                membership_bgr(image[y0:y1, x0:x1], model, self.gains, self.white_level)
                if model.dark
                else next(batch)
                for x0, y0, x1, y1 in rs
            ]
            out[colour] = self._candidates(colour, self.colour_idx[colour], rs, weights, pred)
        return out

    def _shrink_factor(self, colour: str) -> int:
        """How many times a colour's wide windows are shrunk for the coarse search: the
        colour's smallest block stays 4 px or more across, 5 at k = 4 (boxing's partly hidden
        12.6 px shoulder block, shrunk 4 times, came back two frames late; its 17 px hip
        block was lost for five frames, depending on where the 4 x 4 cells fell)."""
        side = min(self.block, float(np.min(self.size[list(self.colour_idx[colour])])))
        return 4 if side >= 20.0 else 3 if side >= 12.0 else 2

    def _shrunk(
        self, image: np.ndarray, rects: Mapping[str, list[tuple[int, int, int, int]]]
    ) -> dict[int, tuple[int, int, np.ndarray]]:
        """The frame shrunk once for all the colours' wide windows of one shrink factor:
        ``k -> (x0, y0, small)``, ``small`` covering the windows' bounding box (its corner on
        the k-pixel grid), for each ``k`` whose windows overlap enough that one shrink of
        their box costs less than one of each (a turn: every colour searching the same room
        for its hidden blocks, 4-5 wide windows a frame)."""
        limit = _COARSE_AREA * self.block**2
        wide: dict[int, list[tuple[int, int, int, int]]] = {}
        for colour, rs in rects.items():
            big = [r for r in rs if (r[2] - r[0]) * (r[3] - r[1]) > limit]
            if big:
                wide.setdefault(self._shrink_factor(colour), []).extend(big)
        out: dict[int, tuple[int, int, np.ndarray]] = {}
        for k, rs in wide.items():
            if len(rs) < 2:
                continue
            x0, y0 = (min(r[0] for r in rs) // k) * k, (min(r[1] for r in rs) // k) * k
            w = (max(r[2] for r in rs) - x0) // k
            h = (max(r[3] for r in rs) - y0) // k
            if w * h * k * k > sum((r[2] - r[0]) * (r[3] - r[1]) for r in rs):
                continue
            out[k] = (x0, y0, _shrink(image[y0 : y0 + k * h, x0 : x0 + k * w], k))
        return out

    def _coarse_first(
        self,
        image: np.ndarray,
        colour: str,
        rects: list[tuple[int, int, int, int]],
        shrunk: Mapping[int, tuple[int, int, np.ndarray]],
    ) -> list[tuple[int, int, int, int]]:
        """``rects`` with each large one (a lost block's search, up to half the frame)
        replaced by the parts of it where a search of the window shrunk ``k`` times finds
        something of the colour, each grown by half a block and a margin: about 1/k² of the
        pixels, and the same candidates at full resolution within those parts. The shrunk
        window is cut from ``shrunk`` where it holds this ``k``."""
        limit = _COARSE_AREA * self.block**2
        if all((x1 - x0) * (y1 - y0) <= limit for x0, y0, x1, y1 in rects):
            return rects
        model = self.models[colour]
        forms = None if model.dark else self._colour_forms(colour)
        sizes = self.size[list(self.colour_idx[colour])]
        k = self._shrink_factor(colour)
        grow = int(0.5 * float(np.max(sizes))) + k + 2
        out: list[tuple[int, int, int, int]] = []
        for x0, y0, x1, y1 in rects:
            w, h = (x1 - x0) // k, (y1 - y0) // k
            if (x1 - x0) * (y1 - y0) <= limit or w < 2 or h < 2:
                out.append((x0, y0, x1, y1))
                continue
            ox, oy = x0, y0  # the frame pixel of the shrunk window's corner
            if k in shrunk:
                # the shared shrink's cells inside the window (its corner moved onto the
                # k-pixel grid, at most k - 1 pixels in)
                sx0, sy0, whole = shrunk[k]
                i0, j0 = -((sx0 - x0) // k), -((sy0 - y0) // k)  # ceil((x0 - sx0) / k)
                small = whole[j0 : (y1 - sy0) // k, i0 : (x1 - sx0) // k]
                ox, oy = sx0 + k * i0, sy0 + k * j0
            else:
                small = _shrink(image[y0 : y0 + k * h, x0 : x0 + k * w], k)
            coarse = membership_bgr(small, model, self.gains, self.white_level, forms=forms)
            found = find_blocks(
                coarse,
                model.min_t,
                min_pixels=max(2, self.min_px // (k * k)),
                max_blocks=24,
                shape=False,
                boundary=False,
            )
            for b in found:
                bx0, by0, bx1, by1 = b.rect
                out.append(
                    (
                        max(x0, ox + k * int(bx0) - grow),
                        max(y0, oy + k * int(by0) - grow),
                        min(x1, ox + k * (int(bx1) + 1) + grow),
                        min(y1, oy + k * (int(by1) + 1) + grow),
                    )
                )
        return _merge_rects(out)

    def _near_windows(self, pred: np.ndarray) -> list[tuple[int, int, int, int] | None]:
        """The first stage's small window of each steadily tracked joint: the extent of its
        block's last region around its centre, plus the prediction's likely error (from its
        recent errors: a block swinging to and fro at speed is predicted worse than one moving
        steadily as fast) and a margin for the blur band."""
        margin = (_MISS_REACH * self.miss + np.maximum(4.0, 0.2 * self.size))[:, None]
        ext = np.where(np.isfinite(self.extent), self.extent, (0.5 * self.size + 2.0)[:, None])
        ext = ext + margin
        ok = (self.lost == 0) & np.isfinite(pred).all(axis=1)
        x0 = np.floor(pred[:, 0] - ext[:, 0])
        y0 = np.floor(pred[:, 1] - ext[:, 1])
        x1 = np.ceil(pred[:, 0] + ext[:, 2]) + 1
        y1 = np.ceil(pred[:, 1] + ext[:, 3]) + 1
        ok &= (x0 >= 0) & (y0 >= 0) & (x1 <= self.width) & (y1 <= self.height)
        out: list[tuple[int, int, int, int] | None] = [None] * N_JOINTS
        for j in np.flatnonzero(ok):
            out[j] = (int(x0[j]), int(y0[j]), int(x1[j]), int(y1[j]))
        return out

    def _settled(
        self,
        idx: list[int],
        near: list[tuple[int, int, int, int] | None],
        blocks: list[Block],
    ) -> dict[int, Block]:
        """The joints of ``idx`` whose block the first stage found whole: the one candidate
        clear of the joint's small window's border, of the block's size, and inside no other
        of the colour's small windows (two windows sharing a block: the assignment decides).
        Candidates cut by the border beside it are parts of something reaching in from
        outside the window (a same-coloured poster behind the shoulder), not the block."""
        own: dict[int, Block] = {}
        for j in idx:
            x0, y0, x1, y1 = near[j]  # type: ignore[misc]
            clear = [
                b
                for b in blocks
                if x0 <= b.centre[0] < x1
                and y0 <= b.centre[1] < y1
                and b.rect[0] > x0
                and b.rect[1] > y0
                and b.rect[2] < x1 - 2
                and b.rect[3] < y1 - 2
            ]
            if len(clear) != 1:
                continue
            b = clear[0]
            if b.merged or not 0.6 <= b.size / self.size[j] <= 1.6:
                continue
            cx, cy = b.centre
            if any(
                k != j and w[0] <= cx < w[2] and w[1] <= cy < w[3]
                for k, w in ((k, near[k]) for k in idx)
                if w is not None
            ):
                continue
            own[j] = b
        return own

    def _colour_forms(self, colour: str) -> np.ndarray:
        forms = self._forms.get(colour)
        if forms is None:
            forms = self._forms[colour] = linear_forms(self.models[colour], self.gains)
        return forms

    def _windows(self, pred: np.ndarray) -> list[tuple[int, int, int, int] | None]:
        """Search window of every joint around its prediction, widening while it is lost."""
        speed = np.hypot(self.vel[:, 0], self.vel[:, 1])
        lost = np.minimum(self.lost, 50)
        grow = lost * 2.0 + (lost > 0)
        r = self.size * np.minimum(self.options.window + grow, self.options.max_lost_window)
        r = np.minimum(r + 1.5 * speed, 0.5 * max(self.width, self.height))
        x0 = np.maximum(0, pred[:, 0] - r)
        x1 = np.minimum(self.width, pred[:, 0] + r + 1)
        y0 = np.maximum(0, pred[:, 1] - r)
        y1 = np.minimum(self.height, pred[:, 1] + r + 1)
        ok = np.isfinite(pred).all(axis=1) & (x1 - x0 >= 2) & (y1 - y0 >= 2)
        out: list[tuple[int, int, int, int] | None] = [None] * N_JOINTS
        for j in np.flatnonzero(ok):
            out[j] = (int(x0[j]), int(y0[j]), int(x1[j]), int(y1[j]))
        # A block never seen, or lost for a while, is looked for within reach of the nearest
        # ancestor that is being tracked, not around a stale prediction.
        for j in np.flatnonzero((self.lost > _STALE) | ~np.isfinite(pred).all(axis=1)):
            win = self._reach_window(int(j))
            if win is not None:
                out[j] = win
        return out

    def _torso_px(self) -> float:
        """The image length of the torso (hip to neck), the scale of the body in pixels."""
        d = float(np.hypot(*(self.pos[_NECK] - self.pos[_HIP])))
        if np.isfinite(d) and d > 2 * self.block:
            return d
        return 12.0 * self.block

    def _anchor(self, j: int) -> tuple[int, float]:
        """Nearest tracked ancestor of ``j`` and the prior length of the chain to it (pixels)."""
        scale = self._torso_px() / _PRIOR_TORSO
        length = 0.0
        a = j
        while PARENT[a] >= 0:
            length += _PRIOR[a] * scale
            a = PARENT[a]
            if self.lost[a] == 0 and np.isfinite(self.pos[a]).all():
                return a, length
        return -1, length

    def _reach_window(self, j: int) -> tuple[int, int, int, int] | None:
        a, length = self._anchor(j)
        if a < 0:
            return None
        r = 1.3 * length + 2.0 * self.size[j]
        cx, cy = self.pos[a]
        x0, x1 = int(max(0, cx - r)), int(min(self.width, cx + r + 1))
        y0, y1 = int(max(0, cy - r)), int(min(self.height, cy + r + 1))
        return (x0, y0, x1, y1) if x1 - x0 >= 2 and y1 - y0 >= 2 else None

    def _candidates(
        self,
        colour: str,
        idx: tuple[int, ...],
        rects: list[tuple[int, int, int, int]],
        memberships: list[np.ndarray],
        pred: np.ndarray,
    ) -> list[Block]:
        """The colour's candidate blocks in its search rectangles (with their memberships)."""
        model = self.models[colour]
        smallest = min(float(self.size[j]) for j in idx)
        out: list[Block] = []
        for (x0, y0, _, _), weights in zip(rects, memberships, strict=True):
            for blk in find_blocks(
                weights,
                model.min_t,
                offset=(x0, y0),
                min_pixels=self.min_px,
                shape=False,
                boundary=False,
            ):
                if blk.size <= _OVERSIZE * smallest:
                    # Twice a block's area or more: perhaps a block touching something of its
                    # colour through a bridge of blur; if an opening cuts block-sized parts
                    # from it, they are the candidates.
                    parts = (
                        self._parts(colour, weights, (x0, y0), blk, smallest)
                        if blk.size > _SPLIT * max(float(self.size[j]) for j in idx)
                        else []
                    )
                    if parts:
                        out.extend(parts)
                    elif not self._is_static(colour, blk):
                        out.append(blk)
                    continue
                # Far bigger than a block: the block in front of something of its colour (a
                # poster, a cushion). The block-sized parts that an opening cuts from it are
                # candidates; each joint expected inside it with none of them near gets the
                # block-sized part around its prediction, with low confidence; the whole
                # region is no block.
                bx0, by0, bx1, by1 = blk.rect
                inside = [
                    j
                    for j in idx
                    if bx0 <= pred[j, 0] <= bx1
                    and by0 <= pred[j, 1] <= by1
                    and self.lost[j] <= _STALE
                ]
                parts = self._parts(colour, weights, (x0, y0), blk, smallest) if inside else []
                out.extend(parts)
                for j in inside:
                    px, py = pred[j]
                    if not any(
                        math.hypot(b.centre[0] - px, b.centre[1] - py) <= self.size[j]
                        for b in parts
                    ):
                        part = local_block(
                            self._without_static(colour, weights, (x0, y0)),
                            model.min_t,
                            (px, py),
                            0.75 * self.size[j],
                            (x0, y0),
                        )
                        if part is not None and part.area >= 0.4 * self.size[j] ** 2:
                            out.append(part)
        return out

    def _parts(
        self,
        colour: str,
        weights: np.ndarray,
        offset: tuple[int, int],
        region: Block,
        smallest: float,
    ) -> list[Block]:
        """The block-sized parts of an oversized region, cut apart by an opening; none if the
        opening cut nothing away (one part holding nearly all of it: one big block)."""
        ox, oy = offset
        x0, y0, x1, y1 = (int(v) for v in region.rect)
        sub = self._without_static(colour, weights, offset)[
            y0 - oy : y1 - oy + 1, x0 - ox : x1 - ox + 1
        ]
        model = self.models[colour]
        parts = split_blocks(sub, model.min_t, smallest, (x0, y0), self.min_px)
        if len(parts) == 1 and parts[0].area >= 0.85 * region.area:
            return []
        return [b for b in parts if 0.4 * smallest**2 <= b.area and b.size <= _OVERSIZE * smallest]

    def _is_static(self, colour: str, blk: Block) -> bool:
        """Whether a candidate is one of the start frame's unclaimed things, unmoved."""
        x, y = blk.centre
        for sx, sy, tol, area in self._static_keys[colour]:
            if abs(sx - x) <= tol and abs(sy - y) <= tol:
                return abs(math.log(max(blk.area, 1.0) / area)) < 0.4
        return False

    def _without_static(
        self, colour: str, weights: np.ndarray, offset: tuple[int, int]
    ) -> np.ndarray:
        """``weights`` with the start frame's unclaimed things of the colour blanked out."""
        ox, oy = offset
        h, w = weights.shape
        out = weights
        for b in self.static[colour]:
            x0, y0, x1, y1 = (int(round(v)) for v in b.rect)
            x0, x1 = max(0, x0 - 2 - ox), min(w, x1 + 3 - ox)
            y0, y1 = max(0, y0 - 2 - oy), min(h, y1 + 3 - oy)
            if x0 < x1 and y0 < y1:
                if out is weights:
                    out = weights.copy()
                out[y0:y1, x0:x1] = 0.0
        mask = self.room.mask(colour) if self.room is not None else None
        if mask is not None:
            room = mask[oy : oy + h, ox : ox + w]
            if room.any():
                out = np.where(room > 0, np.float32(0.0), out)
        return out

    def _assign(
        self,
        colour: str,
        idx: tuple[int, ...],
        pred: np.ndarray,
        windows: Sequence[tuple[int, int, int, int] | None],
        blocks: list[Block],
        xy: np.ndarray,
    ) -> list[tuple[int, Block]]:
        """The colour's joints and the candidates that fit them best (an assignment)."""
        big = 1e6
        # a lost joint is not re-found on the room showing through, unless it was lost a
        # moment ago and is where it was expected (a knee's block, lost for four frames,
        # came back in front of a cushion of its colour)
        room = (
            [self.room.shows(colour, b) for b in blocks]
            if self.room is not None and any(self.lost[j] for j in idx)
            else [False] * len(blocks)
        )

        def near(j: int, b: int) -> bool:
            if self.lost[j] > _STALE:
                return False
            (bx, by), (px, py) = blocks[b].centre, pred[j]
            return math.hypot(bx - px, by - py) <= _ROOM_NEAR * self.size[j]

        cost = np.full((len(idx), len(blocks)), big)
        centres = [blk.centre for blk in blocks]
        log_sizes = [math.log(max(blk.size, 1.0)) for blk in blocks]
        for a, j in enumerate(idx):
            win = windows[a]
            if win is None:
                continue
            lost = int(self.lost[j])
            size = float(self.size[j])
            # searched within reach of an ancestor there is no prediction to prefer; where
            # the joint was last seen still tells two same-coloured joints lost together
            # apart (a boxer's shoulder and hip joint, both anchored at the hip)
            last = (math.nan, math.nan)
            if lost <= _STALE and math.isfinite(pred[j, 0]) and math.isfinite(pred[j, 1]):
                rx, ry = float(pred[j, 0]), float(pred[j, 1])
            else:
                rx, ry = 0.5 * (win[0] + win[2]), 0.5 * (win[1] + win[3])
                last = (float(self.pos[j, 0]), float(self.pos[j, 1]))
            log_size = math.log(size)
            slant = bool(_SLANTS[j] and not self.measured[j])
            row = cost[a]
            for b, (bx, by) in enumerate(centres):
                if not (win[0] <= bx < win[2] and win[1] <= by < win[3]):
                    continue
                if lost:
                    floor = _REACQUIRE_AREA[0] / (max(1.0, blocks[b].aspect) if slant else 1.0)
                    if (room[b] and self.seen[j] and not near(j, b)) or not (
                        floor <= blocks[b].area / size**2 <= _REACQUIRE_AREA[1]
                        and self._plausible(j, blocks[b], xy)
                    ):
                        continue
                d = math.hypot(bx - rx, by - ry)
                row[b] = d / size + 2.0 * abs(log_sizes[b] - log_size)
                if math.isfinite(last[0]) and math.isfinite(last[1]):
                    row[b] += _LAST_SEEN * math.hypot(bx - last[0], by - last[1]) / size
        if len(idx) == 1 or len(blocks) == 1:
            flat = int(np.argmin(cost))
            pairs = [divmod(flat, len(blocks))]
        else:
            rows, cols = linear_sum_assignment(cost)
            pairs = list(zip(rows.tolist(), cols.tolist(), strict=True))
        return [(idx[a], blocks[b]) for a, b in pairs if cost[a, b] < big]

    def _accept(self, j: int, blk: Block, xy: np.ndarray, conf: np.ndarray) -> None:
        """Joint ``j`` is at block ``blk`` this frame."""
        xy[j] = blk.centre
        self._taken[j] = blk
        self.last_area[j] = blk.area
        area_ratio = blk.area / max(self.size[j] ** 2, 1.0)
        conf[j] = min(1.0, max(0.05, 1.25 * min(area_ratio, 1.0 / max(area_ratio, 1e-6))))
        if blk.merged:
            conf[j] = min(conf[j], _MERGED_CONFIDENCE)
        elif area_ratio > 0.6:
            self.measured[j] = True
            self.size[j] = 0.9 * self.size[j] + 0.1 * blk.size
            (cx, cy), (x0, y0, x1, y1) = blk.centre, blk.rect
            self.extent[j] = (cx - x0, cy - y0, x1 - cx, y1 - cy)

    def _plausible(self, j: int, blk: Block, xy: np.ndarray) -> bool:
        """A block re-found after being lost must be within reach of its parent (or of the
        nearest tracked ancestor, by the body's proportions), the hip's within reach of its
        children tracked this frame; a torso block must leave the chest between the hip and
        the neck, and a shoulder's or a hip joint's block must lie toward its end of the
        torso. (Only the hip, which has no parent, is held by its children: a hand held by a
        thing in the room kept its right elbow from being found again.)"""
        x, y = blk.centre
        for c in _HIP_CHILDREN if j == _HIP else ():
            if self.lost[c] == 0 and np.isfinite(xy[c]).all() and np.isfinite(self.bone_px[c]):
                reach = 1.5 * self.bone_px[c] + 2 * self.size[j]
                if math.hypot(x - xy[c, 0], y - xy[c, 1]) > reach:
                    return False
        if j in _TORSO_BLOCKS and not self._spine_straight(j, (x, y), xy):
            return False
        if _SPINE_SIDE[j] and not self._on_its_side(j, (x, y), xy):
            return False
        p = PARENT[j]
        if p < 0:
            return True
        anchor = xy[p] if np.all(np.isfinite(xy[p])) else self.pos[p]
        if np.isfinite(self.bone_px[j]) and np.all(np.isfinite(anchor)) and self.lost[p] == 0:
            reach = 1.5 * self.bone_px[j] + 2 * self.size[j]
        else:
            a, length = self._anchor(j)
            if a < 0:
                return True
            anchor, reach = self.pos[a], 1.3 * length + 2 * self.size[j]
        return bool(np.hypot(x - anchor[0], y - anchor[1]) <= reach)

    def _on_its_side(self, j: int, at: tuple[float, float], xy: np.ndarray) -> bool:
        """Whether a shoulder block at ``at`` lies toward the neck and a hip joint's block
        toward the hip block, along the torso's axis (hip block to neck block, this frame's or
        lately tracked): a shoulder and a hip joint share a colour, and with the back turned
        one was re-found on the other's block. Over the 98 rendered cases the shoulders lie at
        0.74 of the axis or beyond, the hip joints at 0.41 or short of it."""
        ends = []
        for k in (_HIP, _NECK):
            if (end := self._lately(k, xy)) is None:
                return self._near_the_head(j, at, xy)
            ends.append(end)
        hip, axis = ends[0], ends[1] - ends[0]
        length2 = float(axis @ axis)
        if length2 < (2.0 * self.block) ** 2:
            return True
        t = float((np.asarray(at) - hip) @ axis) / length2
        return t > _SPINE_SPLIT if _SPINE_SIDE[j] > 0 else t < _SPINE_SPLIT

    def _lately(self, k: int, xy: np.ndarray) -> np.ndarray | None:
        """Where block ``k`` is this frame, or was lately tracked; None if neither."""
        if np.isfinite(xy[k]).all():
            return xy[k]
        if self.lost[k] <= _STALE and np.isfinite(self.pos[k]).all():
            return self.pos[k]
        return None

    def _near_the_head(self, j: int, at: tuple[float, float], xy: np.ndarray) -> bool:
        """Whether a shoulder block at ``at`` lies within :data:`_HEAD_REACH` of its block
        sides of the head's block (this frame's or lately tracked), for when the torso's axis
        is unknown: turned back to the camera, the actor's left shoulder was re-found on the
        left hip joint's block (both blue) with no torso block tracked, and held it for 50
        frames. A hip joint's block is not judged so (a bow brings it near the head)."""
        head = self._lately(_HEAD, xy)
        if _SPINE_SIDE[j] <= 0 or head is None:
            return True
        return math.hypot(at[0] - head[0], at[1] - head[1]) <= _HEAD_REACH * self.size[j]

    def _spine_straight(self, j: int, at: tuple[float, float], xy: np.ndarray) -> bool:
        """Whether the torso block ``j`` at ``at`` leaves the chest block between the hip and
        the neck blocks tracked this frame: the angle at the chest over 90 degrees (its image
        over the 98 rendered cases is 144 degrees or more; a squat's hip, lost behind a
        thigh, was re-found on a red poster above the neck)."""
        pts = {k: xy[k] for k in _TORSO_BLOCKS if k != j and np.isfinite(xy[k]).all()}
        if len(pts) < 2:
            return True
        pts[j] = np.asarray(at, dtype=float)
        a, b = pts[_HIP] - pts[_CHEST], pts[_NECK] - pts[_CHEST]
        return float(a @ b) < 0.0

    def _update(self, xy: np.ndarray, pred: np.ndarray) -> None:
        found = np.isfinite(xy).all(axis=1)
        steady = found & (self.lost == 0) & np.isfinite(self.pos).all(axis=1)
        v = xy - self.pos
        miss = np.hypot(*(xy - pred).T)
        calm = steady & (np.hypot(v[:, 0], v[:, 1]) < _STILL_PX)
        self.still = np.where(calm, self.still + 1, 0)
        self.miss[steady] += _MISS_RATE * (miss[steady] - self.miss[steady])
        self.vel[steady] = 0.6 * v[steady] + 0.4 * self.vel[steady]
        self.vel[found & ~steady] = 0.0
        self.pos[found] = xy[found]
        self.lost[found] = 0
        self.seen |= found
        gone = ~found
        self.lost[gone] += 1
        self.vel[gone] *= 0.5
        movable = gone & np.isfinite(pred).all(axis=1)
        self.pos[movable] = pred[movable]
        self.bone_px = self._bone_px(xy, self.bone_px)

    def update_models(self, image: np.ndarray, xy: np.ndarray) -> None:
        """Let each colour model follow the light, anchored to the first frame's model."""
        h, w = image.shape[:2]
        cores: list[tuple[str, tuple[int, int, int, int]]] = []
        for colour, idx in self.colour_idx.items():
            if self.models[colour].dark:
                continue
            for j in idx:
                if not np.isfinite(xy[j]).all():
                    continue
                r = max(2, int(self.size[j] * 0.4))
                x, y = int(round(xy[j][0])), int(round(xy[j][1]))
                rect = (max(0, x - r), max(0, y - r), min(w, x + r + 1), min(h, y + r + 1))
                if rect[0] < rect[2] and rect[1] < rect[3]:
                    cores.append((colour, rect))
        weights = membership_windows(image, [(rect, self._colour_forms(c)) for c, rect in cores])
        totals = {colour: np.zeros(3) for colour in self.colour_idx}
        for (colour, (x0, y0, x1, y1)), wgt in zip(cores, weights, strict=True):
            core = wgt >= 0.8
            if np.count_nonzero(core) >= 4:
                totals[colour] += image[y0:y1, x0:x1][core].sum(axis=0)
        for colour, total in totals.items():
            model = self.models[colour]
            if total.any():
                rgb = total[::-1] / self.gains  # B, G, R sums -> white-balanced R, G, B
                self.models[colour] = adapt(model, rgb[:2] / rgb.sum(), self.anchors[colour])
                self._forms.pop(colour, None)
        # The suit's white level (for the head's black) follows brightness flicker: the bright
        # end of the suit around the torso blocks.
        levels = []
        for j in _TORSO_BLOCKS:
            if np.isfinite(xy[j]).all():
                r = int(self.size[j] * 2)
                x, y = int(round(xy[j][0])), int(round(xy[j][1]))
                sub = image[
                    max(0, y - r) : min(h, y + r + 1) : 2, max(0, x - r) : min(w, x + r + 1) : 2
                ]
                if sub.size:
                    grey = cv2.cvtColor(np.ascontiguousarray(sub), cv2.COLOR_BGR2GRAY).ravel()
                    k = int(0.9 * (grey.size - 1))
                    levels.append(float(np.partition(grey, k)[k]))
        if levels:
            self.white_level = 0.7 * self.white_level + 0.3 * float(np.median(levels))

    # -- the paper's plain method ------------------------------------------------------
    def _step_paper(self, image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        xy = np.full((N_JOINTS, 2), np.nan)
        conf = np.zeros(N_JOINTS)
        for colour, joints in self.by_colour.items():
            model = self.nominal[colour]
            # membership_bgr gives membership(model, chroma(image)) (to float rounding)
            # without the per-pixel float64 chromaticity: the same plain method, twice as fast.
            blocks = find_blocks(
                membership_bgr(image, model, None, self.white_level),
                model.min_t,
                min_pixels=self.min_px,
                max_blocks=20,
            )
            taken: set[int] = set()
            for name in joints:
                j = INDEX[name]
                ref = self.pos[j]
                best, best_d = -1, np.inf
                for b, blk in enumerate(blocks):
                    if b in taken:
                        continue
                    d = (
                        np.hypot(*(np.subtract(blk.rect_centre, ref)))
                        if np.all(np.isfinite(ref))
                        else -blk.area
                    )
                    if d < best_d:
                        best, best_d = b, d
                if best >= 0:
                    taken.add(best)
                    xy[j] = blocks[best].rect_centre
                    conf[j] = 1.0
        found = np.all(np.isfinite(xy), axis=1)
        self.pos[found] = xy[found]
        return xy, conf


def _static_key(blk: Block) -> tuple[float, float, float, float]:
    """A thing in the room's (x, y, position tolerance, area), for Tracker._is_static."""
    return (blk.centre[0], blk.centre[1], 0.3 * blk.size, max(blk.area, 1.0))


def _shrink(crop: np.ndarray, k: int) -> np.ndarray:
    """``crop`` shrunk exactly k times (its last k - 1 rows and columns at most are left
    out), each k x k cell to one pixel: its 2 x 2 average for k = 2, its centre pixel for
    k = 3 and the average of its central 2 x 2 for k = 4 (bilinear sampling at the cell's
    centre), OpenCV's fast paths (0.15-0.18 ms for 900x600 pixels at k = 3; averaging 3x3
    takes 1.3 ms)."""
    h, w = crop.shape[0] // k, crop.shape[1] // k
    how = cv2.INTER_AREA if k == 2 else cv2.INTER_LINEAR
    return cv2.resize(crop, (w, h), interpolation=how)


def _fringe(blk: Block, others: list[Block]) -> bool:
    """Whether ``blk`` is the fringe of another colour's block found this frame: a smaller
    patch centred inside its rectangle (where a red block meets the skin, the blend passes
    for orange when blocks are a few pixels across). A block of its own covering part of
    another is, as a rule, larger than that one's visible part. ``others`` are coloured
    blocks only: the hair's blob is wide, and a neck block seen in front of it is inside
    its rectangle."""
    x, y = blk.centre
    return any(
        o.rect[0] <= x <= o.rect[2] and o.rect[1] <= y <= o.rect[3] and blk.area < o.area
        for o in others
    )


def _inside_any(p: tuple[float, float], blocks: list[Block]) -> bool:
    """Whether point ``p`` lies in the rectangle of any of ``blocks``."""
    x, y = p
    return any(b.rect[0] <= x <= b.rect[2] and b.rect[1] <= y <= b.rect[3] for b in blocks)


def _merge_rects(rects: list[tuple[int, int, int, int]]) -> list[tuple[int, int, int, int]]:
    """Merge overlapping rectangles so no pixel is searched twice for one colour."""
    out = [list(r) for r in rects]
    merged = True
    while merged and len(out) > 1:
        merged = False
        for i in range(len(out)):
            for k in range(i + 1, len(out)):
                a, b = out[i], out[k]
                if a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]:
                    out[i] = [min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3])]
                    del out[k]
                    merged = True
                    break
            if merged:
                break
    return [tuple(r) for r in out]  # type: ignore[misc]
