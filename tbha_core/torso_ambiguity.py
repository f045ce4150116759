"""The torso's mirror ambiguity, resolved over the whole clip (ours; method.md §6, §9).

Seen from a few metres, the seven torso blocks are almost a flat pattern, and a flat pattern
has two poses that fit its image nearly equally well (``cv2.SOLVEPNP_IPPE`` returns both):
mirror images about the line of sight, one leaning (or turning) toward the camera, the other
away. Following one of them from frame to frame, as the paper does with its key triangle,
keeps whichever branch the first frame happened to take: an upright actor filmed from above
becomes an actor leaning back, a 360° turn comes out of its edge-on frames facing the wrong
side. Here every frame keeps both poses, and one Viterbi pass over the clip picks the sequence
that turns least from frame to frame and best fits what is known about people and cameras:

- people stand upright and bend forwards far more than backwards or sideways, relative to
  the world's up, which is the same in every frame; one camera cannot measure it (a torso
  tilted the same way in every frame looks like one of other proportions, see
  :mod:`tbha_core.torso`), so it is that of a camera pitched a little down (the pitch of a
  phone or camcorder at chest height filming a whole person);
- the trunk's blocks are sewn on the front: when they are seen, the torso faces the camera;
- when one of a left/right pair (shoulders, hip joints) is seen and the other is hidden, the
  seen one is the nearer.

The chosen poses, or their mirror images (:func:`mirror_poses`) where the fit from those ends
at a lower cost, start the whole-clip torso fit (:mod:`tbha_core.torso`).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from tbha_core.calibration import planar_pose
from tbha_core.errors import CalibrationError, ReconstructionError

#: Indices into the torso's seven points (order of ``torso.TORSO_JOINTS``).
_FRONT = (0, 1, 2)  # hip, chest, neck: on the trunk's front
_PAIRS = ((3, 4), (5, 6))  # (right, left) shoulders and hip joints


@dataclass(frozen=True, slots=True)
class FacingSettings:
    """Costs of the torso's pose, in units of a squared standard deviation.

    sigma_px:        reprojection of one block (soft-L1 beyond it).
    sigma_forward, sigma_back, sigma_side: sine of the torso's lean from the world's up
                     forwards, backwards and sideways.
    sigma_turn_rad:  the torso's rotation from one frame to the next, radians per frame.
    facing_margin:   how far (cosine) the torso may face away while its front blocks are seen.
    pitch_deg:       the camera's pitch (down positive) that sets the world's up. (Taking the
                     up from the poses of the most upright-looking frames instead measured
                     worse: their two poses are seldom symmetric about the truth.)
    roll_deg:        how far the world's up leans toward the image's right (a camera held
                     askew); :mod:`tbha_core.vertical` measures both from the room.
    """

    sigma_px: float = 4.0
    sigma_forward: float = 0.5
    sigma_back: float = 0.15
    sigma_side: float = 0.2
    sigma_turn_rad: float = 0.12
    facing_margin: float = 0.1
    pitch_deg: float = 5.0
    roll_deg: float = 0.0


@dataclass(frozen=True, slots=True)
class TorsoPath:
    """The chosen torso pose of every frame.

    R:      (F, 3, 3) model -> camera; t: (F, 3) metres (the hip joint's model origin).
    up:     (3,) the world's up in the camera frame.
    pitch_deg: the camera pitch that up implies (down positive).
    observed: (F,) bool, the frame had a pose of its own (else interpolated).
    switched: number of frames whose pose is not the better-fitting of its two.
    """

    R: np.ndarray
    t: np.ndarray
    up: np.ndarray
    pitch_deg: float
    observed: np.ndarray
    switched: int


def up_from_pitch(pitch_deg: float, roll_deg: float = 0.0) -> np.ndarray:
    """The world's up in the camera frame (x right, y down) of a camera pitched down, whose
    image sees the up lean ``roll_deg`` toward its right."""
    p, r = np.radians(pitch_deg), np.radians(roll_deg)
    return np.array([np.sin(r) * np.cos(p), -np.cos(r) * np.cos(p), -np.sin(p)])


def candidates(
    uv: np.ndarray, use: np.ndarray, obj: np.ndarray, K: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Both planar poses of every frame.

    uv (F, 7, 2) px of the torso blocks, use (F, 7) bool, obj (7, 3) the blocks in the model
    frame. Each frame with four or more blocks gets IPPE's two poses of the blocks' plane
    pattern, each refined by Levenberg-Marquardt on the full 3D blocks; four of which three
    are the spine's, which IPPE cannot pose, get the best two of
    :func:`tbha_core.calibration.planar_pose`. Returns
    ``(R (F, 2, 3, 3), t (F, 2, 3), valid (F, 2), residual (F, 2, 7) px, NaN if unused)``.
    """
    n, k = uv.shape[:2]
    Rs = np.tile(np.eye(3), (n, 2, 1, 1))
    ts = np.zeros((n, 2, 3))
    valid = np.zeros((n, 2), dtype=bool)
    res = np.full((n, 2, k), np.nan)
    flat = obj.copy()
    flat[:, 2] = 0.0
    for f in range(n):
        sel = use[f]
        if sel.sum() < 4:
            continue
        img = np.ascontiguousarray(uv[f, sel], dtype=np.float64)
        try:
            m, rv, tv, _ = cv2.solvePnPGeneric(
                np.ascontiguousarray(flat[sel]), img, K, None, flags=cv2.SOLVEPNP_IPPE
            )
        except cv2.error:
            m = 0
        if m == 0 and sel.sum() == 4:
            # the spine's three blocks and one shoulder: no homography (see planar_pose)
            try:
                poses = planar_pose(flat[sel], img, K[0, 0], K[0, 2], K[1, 2])
            except CalibrationError:
                continue
            rv = [cv2.Rodrigues(R)[0] for R, _, _ in poses]
            tv = [t.reshape(3, 1) for _, t, _ in poses]
            m = len(poses)
        for s in range(min(m, 2)):
            r, tt = cv2.solvePnPRefineLM(
                np.ascontiguousarray(obj[sel]), img, K, None, rv[s].copy(), tv[s].copy()
            )
            R = cv2.Rodrigues(r)[0]
            pc = obj @ R.T + tt.ravel()
            if not np.all(np.isfinite(pc)) or np.any(pc[sel, 2] <= 0.05):
                continue
            Rs[f, s], ts[f, s], valid[f, s] = R, tt.ravel(), True
            proj = pc[:, :2] / pc[:, 2:3] * K[0, 0] + K[:2, 2]
            res[f, s, sel] = np.linalg.norm(proj[sel] - uv[f, sel], axis=-1)
    return Rs, ts, valid, res


def lean_cost(R: np.ndarray, up: np.ndarray, s: FacingSettings) -> np.ndarray:
    """Cost (...) of each pose's lean from ``up``: forwards, backwards and sideways."""
    u, w = R[..., :, 1], R[..., :, 2]  # model up and forward in the camera frame
    tilt = u - np.sum(u * up, axis=-1, keepdims=True) * up
    wh = w - np.sum(w * up, axis=-1, keepdims=True) * up
    wh /= np.linalg.norm(wh, axis=-1, keepdims=True) + 1e-9
    fwd = np.sum(tilt * wh, axis=-1)
    side = np.linalg.norm(tilt - fwd[..., None] * wh, axis=-1)
    # a torso upside down (u against up) is as bad as a full backward bend
    fwd = np.where(np.sum(u * up, axis=-1) < 0, -np.abs(fwd) - 1.0, fwd)
    lean = np.where(fwd > 0, fwd / s.sigma_forward, fwd / s.sigma_back)
    return lean**2 + (side / s.sigma_side) ** 2


def evidence_cost(
    R: np.ndarray, t: np.ndarray, obj: np.ndarray, use: np.ndarray, s: FacingSettings
) -> np.ndarray:
    """Cost (F, 2) of what the seen and hidden blocks say about each pose.

    Front blocks seen: the torso's forward axis must not point away from the camera. One of
    a left/right pair seen, the other not: the seen one must not be the farther.
    """
    w = R[..., :, 2]
    # a frame without a pose has t = 0: it faces nowhere (and costs nothing here)
    centre = t / np.maximum(np.linalg.norm(t, axis=-1, keepdims=True), 1e-9)
    facing = -np.sum(w * centre, axis=-1)  # > 0: the front faces the camera
    n_front = use[:, list(_FRONT)].sum(axis=1)[:, None]
    cost = n_front * (np.maximum(0.0, s.facing_margin - facing) / 0.1) ** 2
    depth = np.einsum("fsab,jb->fsja", R, obj)[..., 2]  # (F, 2, 7) relative depths
    for a, b in _PAIRS:
        for seen, hidden in ((a, b), (b, a)):
            only = (use[:, seen] & ~use[:, hidden])[:, None]
            behind = np.maximum(0.0, depth[..., seen] - depth[..., hidden] + 0.02) / 0.05
            cost = cost + np.where(only, behind**2, 0.0)
    return cost


def reprojection_cost(res: np.ndarray, s: FacingSettings) -> np.ndarray:
    """Soft-L1 cost (F, 2) of the blocks' reprojection errors (F, 2, 7) px."""
    z = (np.nan_to_num(res) / s.sigma_px) ** 2
    return np.sum(2.0 * (np.sqrt(1.0 + z) - 1.0), axis=-1)


def _angle(Ra: np.ndarray, Rb: np.ndarray) -> np.ndarray:
    """Geodesic angles (..., A, B) between rotations Ra (..., A, 3, 3) and Rb (..., B, 3, 3)."""
    tr = np.einsum("...aij,...bij->...ab", Ra, Rb)
    return np.arccos(np.clip((tr - 1.0) / 2.0, -1.0, 1.0))


def viterbi(unary: np.ndarray, pair: np.ndarray) -> tuple[np.ndarray, float]:
    """Best state sequence of a chain: unary (N, S), pair (N - 1, S, S); returns (states, cost)."""
    n, S = unary.shape
    D = unary[0].copy()
    back = np.zeros((n, S), dtype=np.int64)
    for i in range(1, n):
        tot = D[:, None] + pair[i - 1]
        back[i] = np.argmin(tot, axis=0)
        D = tot[back[i], np.arange(S)] + unary[i]
    states = np.zeros(n, dtype=np.int64)
    states[-1] = int(np.argmin(D))
    for i in range(n - 1, 0, -1):
        states[i - 1] = back[i, states[i]]
    return states, float(D.min())


def choose_path(
    uv: np.ndarray,
    use: np.ndarray,
    obj: np.ndarray,
    K: np.ndarray,
    settings: FacingSettings = FacingSettings(),
) -> TorsoPath:
    """Candidates, the world's up and the pose sequence (see the module text).

    uv (F, 7, 2) px of the torso blocks (gap-filled); use (F, 7) bool observed; obj (7, 3)
    the blocks in the model frame. Frames with fewer than four blocks take their pose by
    interpolation between their neighbours.
    """
    s = settings
    Rs, ts, valid, res = candidates(uv, use, obj, K)
    obs = np.flatnonzero(valid.any(axis=1))
    if obs.size == 0:
        raise ReconstructionError(
            "no frame shows four torso blocks (hip, chest, neck, shoulders, hip joints); "
            "check the tracks of the torso"
        )
    R, t, v = Rs[obs], ts[obs], valid[obs]
    base = reprojection_cost(res[obs], s) + evidence_cost(R, t, obj, use[obs], s)
    base = np.where(v, base, np.inf)
    gap = np.diff(obs).astype(float)
    turn = _angle(R[:-1], R[1:])  # (N-1, 2, 2)
    pair = (turn / (s.sigma_turn_rad * gap[:, None, None])) ** 2
    up = up_from_pitch(s.pitch_deg, s.roll_deg)
    states, _ = viterbi(base + lean_cost(R, up, s), pair)
    rows = np.arange(obs.size)
    chosen_R, chosen_t = R[rows, states], t[rows, states]
    better = np.argmin(np.where(v, reprojection_cost(res[obs], s), np.inf), axis=1)
    switched = int(np.sum(states != better))
    return TorsoPath(
        *fill_poses(obs, chosen_R, chosen_t, uv.shape[0]),
        up=up,
        pitch_deg=float(np.degrees(np.arcsin(np.clip(-up[2], -1.0, 1.0)))),
        observed=np.isin(np.arange(uv.shape[0]), obs),
        switched=switched,
    )


def mirror_poses(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The mirror images (F, 3, 3) of poses R (F, 3, 3) at t (F, 3): the model's forward axis
    reflected across the line of sight to t, by the smallest rotation: near the other of a
    flat pattern's two poses (IPPE's also turns a little about the forward axis; a fit
    started here finds it). A torso facing along its line of sight is its own mirror
    image."""
    sight = t / np.maximum(np.linalg.norm(t, axis=-1, keepdims=True), 1e-12)
    w = R[:, :, 2]
    twin = 2.0 * np.sum(w * sight, axis=-1, keepdims=True) * sight - w
    axis = np.cross(w, twin)
    sin = np.linalg.norm(axis, axis=-1, keepdims=True)
    angle = np.arctan2(sin, np.sum(w * twin, axis=-1, keepdims=True))
    turn = Rotation.from_rotvec(axis / np.maximum(sin, 1e-12) * angle)
    return turn.as_matrix() @ R


def fill_poses(
    obs: np.ndarray, R: np.ndarray, t: np.ndarray, n: int
) -> tuple[np.ndarray, np.ndarray]:
    """Poses of all n frames from those of frames ``obs``: slerp inside, held at the ends."""
    frames = np.arange(n)
    inside = np.clip(frames, obs[0], obs[-1])
    if obs.size == 1:
        return np.repeat(R, n, axis=0), np.repeat(t, n, axis=0)
    rot = Slerp(obs, Rotation.from_matrix(R))(inside).as_matrix()
    tt = np.stack([np.interp(inside, obs, t[:, a]) for a in range(3)], axis=-1)
    return rot, tt
