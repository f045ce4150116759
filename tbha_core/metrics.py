"""Evaluation of reconstructed and tracked joints against ground truth.

3D: one similarity (scale, rotation, translation; Umeyama 1991) aligns the whole predicted clip
onto the truth, then MPJPE is the mean joint distance in millimetres. A monocular
reconstruction knows its scale only through the user's height and its world frame only through
the calibration, so one alignment per clip (not per frame) is the fair comparison: it forgives
the gauge, never a pose.

2D: pixel-error statistics over the visible joints and identity swaps (a joint's estimate that
sits on another joint's truth).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.spatial.transform import Rotation

from tbha_core.skeleton import JOINTS, N_JOINTS

if TYPE_CHECKING:
    from tbha_core.bvh import BvhMotion


def _check_pair(pred: np.ndarray, truth: np.ndarray, dim: int) -> tuple[np.ndarray, np.ndarray]:
    p = np.asarray(pred, dtype=float)
    q = np.asarray(truth, dtype=float)
    if p.ndim != 3 or p.shape[1:] != (N_JOINTS, dim):
        raise ValueError(f"pred: expected shape (F, {N_JOINTS}, {dim}), got {p.shape}")
    if q.shape != p.shape:
        raise ValueError(f"truth: expected shape {p.shape} like pred, got {q.shape}")
    return p, q


def similarity_align(
    pred: np.ndarray, truth: np.ndarray
) -> tuple[np.ndarray, float, np.ndarray, np.ndarray]:
    """Align ``pred`` (F, 16, 3) onto ``truth`` (F, 16, 3) by one similarity for the whole clip.

    Joints that are NaN in either array are ignored for the fit (and stay NaN in the result).
    Returns ``(aligned, scale, R, t)`` with ``aligned = scale * pred @ R.T + t``.
    """
    p, q = _check_pair(pred, truth, 3)
    ok = np.all(np.isfinite(p), axis=-1) & np.all(np.isfinite(q), axis=-1)
    if ok.sum() < 3:
        raise ValueError("similarity_align needs at least 3 joints known in both arrays")
    a, b = p[ok], q[ok]
    ma, mb = a.mean(axis=0), b.mean(axis=0)
    ac, bc = a - ma, b - mb
    rot, _ = Rotation.align_vectors(bc, ac)
    R = rot.as_matrix()
    rotated = ac @ R.T
    denom = float(np.sum(ac * ac))
    scale = float(np.sum(rotated * bc) / denom) if denom > 0 else 1.0
    t = mb - scale * (R @ ma)
    aligned = scale * p @ R.T + t
    return aligned, scale, R, t


def joint_errors_mm(pred: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Per-joint, per-frame distances (F, 16) in mm after :func:`similarity_align` (NaN unknown)."""
    aligned, _, _, _ = similarity_align(pred, truth)
    return np.linalg.norm(aligned - np.asarray(truth, dtype=float), axis=-1) * 1000.0


def mpjpe_mm(pred: np.ndarray, truth: np.ndarray) -> float:
    """Mean per-joint position error in millimetres after one similarity over the clip."""
    err = joint_errors_mm(pred, truth)
    return float(np.nanmean(err))


def known_share(pred: np.ndarray) -> float:
    """The share (0..1) of joint-frames that ``pred`` (F, 16, 3) gives (not NaN): MPJPE counts
    only those, so a reconstruction that leaves more unknown must say so beside it."""
    p = np.asarray(pred, dtype=float)
    return float(np.mean(np.all(np.isfinite(p), axis=-1))) if p.size else 0.0


def errors_2d(
    pred_xy: np.ndarray,
    truth_xy: np.ndarray,
    visible: np.ndarray,
    *,
    swap_margin_px: float = 3.0,
) -> dict[str, Any]:
    """2D tracking errors of ``pred_xy`` (F, 16, 2) px against ``truth_xy`` over ``visible``.

    ``visible`` (F, 16) bool says where the truth counts (e.g. the block is not hidden).
    A joint whose estimate is missing (NaN) where visible is counted in ``missing``.
    An identity swap is a frame where joint j's estimate lies nearer another joint k's truth
    than its own truth by more than ``swap_margin_px``; consecutive such frames of the same
    joint make one swap event.

    Returns a dict: ``median_px``, ``p95_px``, ``share_over_5px`` (0..1), ``n`` (joints
    compared), ``missing``, ``swap_events`` (count), ``swap_frames`` (joint-frames swapped),
    ``swap_lengths`` (frames per event), ``swaps`` (list of dicts joint, with, start, length).
    """
    p, q = _check_pair(pred_xy, truth_xy, 2)
    vis = np.asarray(visible, dtype=bool)
    if vis.shape != p.shape[:2]:
        raise ValueError(f"visible: expected shape {p.shape[:2]}, got {vis.shape}")
    known = np.all(np.isfinite(p), axis=-1)
    vis &= np.all(np.isfinite(q), axis=-1)
    use = vis & known
    err = np.linalg.norm(p - q, axis=-1)
    e = err[use]
    out: dict[str, Any] = {
        "n": int(use.sum()),
        "missing": int((vis & ~known).sum()),
        "median_px": float(np.median(e)) if e.size else float("nan"),
        "p95_px": float(np.percentile(e, 95)) if e.size else float("nan"),
        "share_over_5px": float(np.mean(e > 5.0)) if e.size else float("nan"),
    }
    # distance of every estimate to every truth of the same frame: (F, 16 est, 16 truth)
    cross = np.linalg.norm(p[:, :, None, :] - q[:, None, :, :], axis=-1)
    cross[~vis[:, None, :].repeat(N_JOINTS, axis=1)] = np.inf
    own = np.diagonal(cross, axis1=1, axis2=2).copy()
    np.einsum("fjj->fj", cross)[...] = np.inf
    nearest_other = np.argmin(cross, axis=2)
    other_dist = np.take_along_axis(cross, nearest_other[..., None], axis=2)[..., 0]
    swapped = use & (other_dist + swap_margin_px < own)

    swaps: list[dict[str, Any]] = []
    for j in range(N_JOINTS):
        col = swapped[:, j].astype(np.int8)
        edges = np.diff(np.concatenate([[0], col, [0]]))
        starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        for s, e_ in zip(starts, ends, strict=True):
            others = nearest_other[s:e_, j]
            swaps.append(
                {
                    "joint": JOINTS[j],
                    "with": JOINTS[int(np.bincount(others).argmax())],
                    "start": int(s),
                    "length": int(e_ - s),
                }
            )
    out["swap_events"] = len(swaps)
    out["swap_frames"] = int(swapped.sum())
    out["swap_lengths"] = [s["length"] for s in swaps]
    out["swaps"] = swaps
    return out


def exported_points(bvh: BvhMotion, metres_per_unit: float = 0.01) -> np.ndarray:
    """Our 16 joints ``(F, 16, 3)`` metres, read back from a BVH written by ``write_bvh``.

    Each joint is the export joint that sits at it (``bvh_write.LAYOUT``); the head centre is
    the midpoint of the Head joint and its End Site, as the writer places them. Used to check
    that the file's own forward kinematics reproduce the reconstructed points.
    """
    from tbha_core.bvh import world_pose
    from tbha_core.bvh_write import LAYOUT

    wp = world_pose(bvh)
    first: dict[str, int] = {}
    for k, joint in enumerate(LAYOUT):
        if joint.ours is not None:
            first.setdefault(joint.ours, k)
    out = wp.positions[:, [first[name] for name in JOINTS]].copy()
    head = first["head"]
    if head in bvh.end_site_parents:
        end = wp.end_sites[:, list(bvh.end_site_parents).index(head)]
        out[:, JOINTS.index("head")] = 0.5 * (wp.positions[:, head] + end)
    return out * metres_per_unit
