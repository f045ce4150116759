"""The depth ambiguity, resolved over the whole clip (ours; method.md §5, §9).

Ray–sphere gives every limb joint two depths. The paper takes the root nearer the previous
frame, which locks onto the wrong branch after a limb passes through the image plane: there
the two roots meet and both continuations look equally near. Here each limb chain (head;
shoulder → elbow → hand; hip joint → knee → foot) has ``2 ** k`` root combinations per frame,
and one dynamic programme (Viterbi) over the clip picks the sequence that minimises the
joints' acceleration (which tells a limb crossing the image plane from one bouncing off it)
plus penalties for impossible joint angles (:mod:`tbha_core.limits`), and, where the
tracker measured them, the blocks' areas in the image: of the two roots one puts the block
nearer the camera, and often turned toward it, the other farther and turned away
(:class:`AreaEvidence`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tbha_core.limits import balance_costs, limit_violations, posture_costs
from tbha_core.raysphere import RootCase, ray_sphere
from tbha_core.skeleton import INDEX
from tbha_core.surface import block_areas

#: (root joint, joints solved in turn from it)
CHAINS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("neck", ("head",)),
    ("r_shoulder", ("r_elbow", "r_hand")),
    ("l_shoulder", ("l_elbow", "l_hand")),
    ("r_hip", ("r_knee", "r_foot")),
    ("l_hip", ("l_knee", "l_foot")),
)


#: The limb blocks whose measured area scores the roots: on the limbs beyond the shoulders and
#: hip joints, each where it and the joints that turn it (the other end of its segment) were
#: tracked in that frame: a filled-in elbow does not tell which way the hand's block faces.
_AREA_NEEDS: dict[int, tuple[int, ...]] = {
    INDEX[f"{s}_{a}"]: tuple(INDEX[f"{s}_{b}"] for b in needs)
    for s in ("r", "l")
    for a, needs in (
        ("elbow", ("elbow", "hand")),
        ("hand", ("elbow", "hand")),
        ("knee", ("knee", "foot")),
        ("foot", ("knee", "foot")),
    )
}
#: The trunk's blocks that calibrate the areas (facing the camera with the trunk; the
#: shoulder and hip-joint blocks ride on the limbs).
_AREA_SCALE_JOINTS: tuple[int, ...] = tuple(INDEX[n] for n in ("hip", "chest", "neck"))


@dataclass(frozen=True, slots=True)
class AreaEvidence:
    """The tracked blocks' areas as evidence for the depth roots.

    area:   (F, 16) measured areas, pixels, NaN where a block was not tracked.
    height: the actor's stature (the blocks' offsets from the joints scale with it).
    f:      the focal length, pixels.
    weight: the cost of a block ``e`` times larger or smaller than predicted.
    The suit's block size is not known: it is read off the trunk's blocks, whose pose the
    torso fit gives (:func:`tbha_core.surface.block_areas` predicts the rest from it). The
    log-ratio is clipped at ``clip`` (a block half hidden by another limb is not evidence of
    a turn), and ``floor`` (a fraction of the trunk's median block area) keeps a sliver from
    counting as nothing. Each block's own bias against the model (a thinner limb than the
    model's, a block partly round its edge) is read off the frames where the roots predict
    its area within ``sure_ratio`` of each other (at least ``min_sure`` of them).
    """

    area: np.ndarray
    height: float
    f: float
    weight: float
    clip: float = 1.5
    floor: float = 0.05
    sure_ratio: float = 1.1
    min_sure: int = 10


def _area_scale(ev: AreaEvidence, torso: np.ndarray) -> tuple[float, float] | None:
    """(block side m, floor px) from the trunk's blocks; None if too few were tracked.

    The suit's blocks are all one size: the trunk's (flat), whose pose the torso fit gives,
    measure it."""
    idx = list(_AREA_SCALE_JOINTS)
    meas = ev.area[:, idx]
    pred = block_areas(np.nan_to_num(torso), ev.height, ev.f, 1.0)[:, idx]  # per m²
    ok = np.isfinite(meas) & (pred > 0) & np.all(np.isfinite(torso[:, idx]), axis=-1)
    if ok.sum() < 10:
        return None
    side = float(np.sqrt(np.median(meas[ok] / pred[ok])))
    return side, ev.floor * float(np.median(meas[ok]))


def _area_costs(
    base: np.ndarray,
    cand: ChainCandidates,
    joints: tuple[int, ...],
    ev: AreaEvidence,
    scale: tuple[float, float],
) -> np.ndarray:
    """(F, S) cost of each root combination's predicted block areas against the measured."""
    n, S = cand.points.shape[:2]
    cost = np.zeros((n, S))
    cols = [j for j in joints if j in _AREA_NEEDS]
    if not cols:
        return cost
    side, floor = scale
    meas = np.where(
        np.stack([np.all(np.isfinite(ev.area[:, _AREA_NEEDS[j]]), axis=1) for j in cols], 1),
        ev.area[:, cols],
        np.nan,
    )
    pred = np.empty((S, n, len(cols)))
    for s in range(S):
        pose = base.copy()
        pose[:, list(joints)] = cand.points[:, s]
        pred[s] = block_areas(pose, ev.height, ev.f, side)[:, cols]
    # each block's own bias (its limb's girth, its seams) from the frames where the roots
    # agree on its area, so that only the difference between the roots counts
    lo, hi = pred.min(axis=0), pred.max(axis=0)
    sure = np.isfinite(meas) & (lo > 0) & (hi <= ev.sure_ratio * lo)
    bias = np.ones(len(cols))
    for c in range(len(cols)):
        if sure[:, c].sum() >= ev.min_sure:
            bias[c] = float(np.median(meas[sure[:, c], c] / (0.5 * (lo + hi))[sure[:, c], c]))
    seen = np.isfinite(meas)
    for s in range(S):
        ratio = np.log((np.where(seen, meas, 0.0) + floor) / (bias * pred[s] + floor))
        cost[:, s] = ev.weight * np.sum(
            np.where(seen, np.clip(ratio, -ev.clip, ev.clip), 0.0) ** 2, axis=-1
        )
    return cost


@dataclass(frozen=True, slots=True)
class ChainCandidates:
    """Root combinations of one chain.

    points:  (F, S, k, 3) camera-frame positions of the chain's k joints for each of the
             S = 2**k combinations (bit i of the state: joint i took its far root).
    missed:  (F, S, k) bool, the ray missed the bone sphere (closest approach used).
    gap:     (F, S, k) metres between the two roots the joint chose from.
    """

    points: np.ndarray
    missed: np.ndarray
    gap: np.ndarray


def chain_candidates(
    rays: np.ndarray, root: np.ndarray, joints: tuple[int, ...], lengths: np.ndarray
) -> ChainCandidates:
    """All root combinations of a chain: ``rays`` (F, 16, 3) unit, ``root`` (F, 3) known."""
    n, k = rays.shape[0], len(joints)
    S = 2**k
    pts = np.zeros((n, S, k, 3))
    missed = np.zeros((n, S, k), dtype=bool)
    gap = np.zeros((n, S, k))
    for s in range(S):
        parent = root
        for i, j in enumerate(joints):
            sol = ray_sphere(rays[:, j], parent, lengths[j])
            far = (s >> i) & 1
            depth = np.where(far == 1, sol.far, sol.near)
            p = depth[:, None] * rays[:, j]
            pts[:, s, i] = p
            missed[:, s, i] = sol.case == RootCase.NONE
            gap[:, s, i] = sol.far - sol.near
            parent = p
    return ChainCandidates(pts, missed, gap)


def _unary_limits(
    base: np.ndarray,
    cand: ChainCandidates,
    joints: tuple[int, ...],
    sigma_limit: float,
    posture_weight: float = 0.0,
    balance_weight: float = 0.0,
    up: np.ndarray | None = None,
) -> np.ndarray:
    """(F, S) cost of impossible joint angles of each combination, the rest of the body fixed,
    plus ``posture_weight`` times the posture prior (straighter hinges preferred) and
    ``balance_weight`` times the balance prior (feet under the body, level with the world's
    ``up``)."""
    n, S = cand.points.shape[:2]
    cost = np.zeros((n, S))
    for s in range(S):
        pose = base.copy()
        pose[:, list(joints)] = cand.points[:, s]
        cost[:, s] = np.sum((limit_violations(pose) / sigma_limit) ** 2, axis=-1)
        if posture_weight:
            cost[:, s] += posture_weight * np.sum(posture_costs(pose), axis=-1)
        if balance_weight:
            cost[:, s] += balance_weight * np.sum(balance_costs(pose, up=up), axis=-1)
    return cost


def viterbi_second_order(
    unary: np.ndarray, points: np.ndarray, sigma_acc: np.ndarray
) -> np.ndarray:
    """State sequence (F,) minimising unary costs plus squared accelerations.

    unary: (F, S); points: (F, S, k, 3); sigma_acc: (k,) metres per frame² per joint.
    The state of the programme is the pair (previous, current).
    """
    n, S = unary.shape
    if n == 1:
        return np.array([int(np.argmin(unary[0]))])
    w = 1.0 / np.asarray(sigma_acc) ** 2

    def vel_cost(t: int) -> np.ndarray:  # (S_prev, S_cur), a weak tie-break
        d = points[t][None, :] - points[t - 1][:, None]
        return 0.01 * np.sum(np.sum(d * d, axis=-1) * w, axis=-1)

    # The weighted squared acceleration |p_t[c] - 2 p_t-1[b] + p_t-2[a]|^2 of every triple of
    # states, from each frame's squared norms and each pair of frames' dot products, all
    # frames at once (one frame at a time, it was a third of a minute's reconstruction).
    flat = (points * np.sqrt(w)[None, None, :, None]).reshape(n, S, -1)
    sq = np.einsum("tsd,tsd->ts", flat, flat)
    near = np.einsum("tbd,tcd->tbc", flat[1:-1], flat[2:])  # t-1 and t
    far = np.einsum("tad,tcd->tac", flat[:-2], flat[2:])  # t-2 and t
    back2 = np.einsum("tad,tbd->tab", flat[:-2], flat[1:-1])  # t-2 and t-1
    # D[a, b]: best cost of a sequence ending with states a at t-1 and b at t
    D = unary[0][:, None] + unary[1][None, :] + vel_cost(1)
    back = np.zeros((n, S, S), dtype=np.int64)
    for t in range(2, n):
        i = t - 2
        c_acc = (
            sq[t][None, None, :]
            + 4.0 * sq[t - 1][None, :, None]
            + sq[t - 2][:, None, None]
            - 4.0 * near[i][None, :, :]
            + 2.0 * far[i][:, None, :]
            - 4.0 * back2[i][:, :, None]
        )  # (a, b, c)
        total = D[:, :, None] + c_acc  # (a, b, c)
        back[t] = np.argmin(total, axis=0)
        D = np.min(total, axis=0) + unary[t][None, :] + vel_cost(t)
    states = np.zeros(n, dtype=np.int64)
    a, b = np.unravel_index(int(np.argmin(D)), D.shape)
    states[-1], states[-2] = b, a
    for t in range(n - 1, 1, -1):
        states[t - 2] = back[t, states[t - 1], states[t]]
    return states


#: Chains resolved together: the legs share one programme, so the balance prior sees both feet.
GROUPS: tuple[tuple[int, ...], ...] = ((0,), (1,), (2,), (3, 4))


def combine(cands: list[ChainCandidates]) -> ChainCandidates:
    """The product of independent chains' candidates: state ``s1 + S1 * s2 + ...``."""
    out = cands[0]
    for c in cands[1:]:
        n, s1, k1 = out.points.shape[:3]
        s2, k2 = c.points.shape[1:3]
        a = np.tile(np.arange(s1), s2)  # state of the first part
        b = np.repeat(np.arange(s2), s1)
        out = ChainCandidates(
            np.concatenate([out.points[:, a], c.points[:, b]], axis=2),
            np.concatenate([out.missed[:, a], c.missed[:, b]], axis=2),
            np.concatenate([out.gap[:, a], c.gap[:, b]], axis=2),
        )
    return out


def resolve_limbs(
    rays: np.ndarray,
    torso: np.ndarray,
    lengths: np.ndarray,
    *,
    fps: float,
    accel_ms2: tuple[float, float] = (12.0, 12.0),
    sigma_limit: float = 0.05,
    posture_weight: float = 0.0,
    balance_weight: float = 0.0,
    ambiguity_gap_m: float = 0.03,
    area: AreaEvidence | None = None,
    up: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Place every limb joint on its ray, choosing roots over the clip.

    rays (F, 16, 3) unit; torso (F, 16, 3) camera-frame torso joints (others NaN); lengths
    (16,); accel_ms2: typical acceleration of a chain's first and last joint (elbow, hand),
    m/s². Returns ``(points, missed, ambiguous)``: the full pose (F, 16, 3), bool (F, 16)
    where a ray missed its bone sphere, bool (F, 16) where the chosen root was within
    ``ambiguity_gap_m`` of the other one. area: the tracked blocks' areas, scored against
    each root combination's (:class:`AreaEvidence`). up: the world's up in the camera frame,
    which levels the balance prior's depth (None: the camera's -Y).
    """
    pts = np.array(torso, dtype=float)
    scale = _area_scale(area, pts) if area is not None else None
    n = pts.shape[0]
    missed = np.zeros((n, pts.shape[1]), dtype=bool)
    ambiguous = np.zeros_like(missed)
    acc = np.asarray(accel_ms2, dtype=float) / fps**2
    rows = np.arange(n)
    for group in GROUPS:
        parts: list[ChainCandidates] = []
        joints_l: list[int] = []
        sigma_l: list[float] = []
        for c in group:
            root_name, names = CHAINS[c]
            js = tuple(INDEX[j] for j in names)
            parts.append(chain_candidates(rays, pts[:, INDEX[root_name]], js, lengths))
            joints_l += js
            sigma_l += list(acc[-len(js) :])
        cand, joints = combine(parts), tuple(joints_l)
        base = np.nan_to_num(pts, nan=0.0)
        unary = _unary_limits(
            base,
            cand,
            joints,
            sigma_limit,
            posture_weight,
            balance_weight if len(group) > 1 else 0.0,
            up,
        )
        if area is not None and scale is not None:
            unary = unary + _area_costs(base, cand, joints, area, scale)
        states = viterbi_second_order(unary, cand.points, np.array(sigma_l))
        pts[:, list(joints)] = cand.points[rows, states]
        missed[:, list(joints)] = cand.missed[rows, states]
        ambiguous[:, list(joints)] = (cand.gap[rows, states] < ambiguity_gap_m) & ~cand.missed[
            rows, states
        ]
    return pts, missed, ambiguous
