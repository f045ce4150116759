"""The torso fit's least-squares problem (:func:`tbha_core.torso.fit_torso`): its residuals
and their exact sparse Jacobian.

Unknowns: the model's dimensions but the spine (which holds the scale), then per frame a
rotation vector (a rotation applied before ``R_base``) and a translation. Residuals, in order:

1. every torso block's reprojection, across and along the trunk's up in the image (the
   shoulder and hip-joint blocks ride up and down with the limbs, so they count less along);
2. the lean from the world's up, forwards-or-backwards and sideways, soft-L1;
3. the facing prior: the torso turned away while its front blocks are seen;
4. the dimensions against those read off the upright frames;
5. the pose's acceleration from frame to frame;
6. the translation's acceleration along the level line of sight, soft-L1;
7. the translation's velocity along the level line of sight while both feet stand still in
   the image, soft-L1.

The Jacobian is exact, so that the solver does not spend 27 residual evaluations per
iteration on differencing (a minute's fit: 2.2 of its 4.6 s). The derivative of a rotation
vector's matrix uses the left Jacobian of SO(3): R(v + d) = exp([J_l(v) d]x) R(v), so a
vector a = R(v) b moves by -[a]x J_l(v) d.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.ndimage import maximum_filter1d
from scipy.signal import savgol_filter
from scipy.spatial.transform import Rotation

from tbha_core.skeleton import INDEX

#: Half-length (metres) of the trunk's up drawn from each block to find its image direction.
UP_STEP_M = 0.05


def left_jacobian(rv: np.ndarray) -> np.ndarray:
    """(F, 3, 3) the left Jacobian of SO(3) at rotation vectors ``rv`` (F, 3)."""
    th = np.linalg.norm(rv, axis=-1)
    K = _skew(rv)
    small = th < 1e-6
    ts = np.where(small, 1.0, th)
    a = np.where(small, 0.5 - th**2 / 24.0, (1.0 - np.cos(ts)) / ts**2)
    b = np.where(small, 1.0 / 6.0 - th**2 / 120.0, (ts - np.sin(ts)) / ts**3)
    return np.eye(3) + a[:, None, None] * K + b[:, None, None] * (K @ K)


def _skew(v: np.ndarray) -> np.ndarray:
    out = np.zeros(v.shape + (3,))
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    out[..., 0, 1], out[..., 0, 2] = -z, y
    out[..., 1, 0], out[..., 1, 2] = z, -x
    out[..., 2, 0], out[..., 2, 1] = -y, x
    return out


def _projection_jacobian(p: np.ndarray) -> np.ndarray:
    """(..., 2, 3) d(p_xy / p_z) / dp."""
    z = np.maximum(p[..., 2], 1e-3)
    out = np.zeros(p.shape[:-1] + (2, 3))
    out[..., 0, 0] = out[..., 1, 1] = 1.0 / z
    out[..., 0, 2] = -p[..., 0] / z**2
    out[..., 1, 2] = -p[..., 1] / z**2
    return out


def _soft_l1(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """sign(u) sqrt(2 (sqrt(1 + u²) - 1)) and its derivative (1 at 0)."""
    s = np.sqrt(1.0 + u * u)
    return np.sign(u) * np.sqrt(2.0 * (s - 1.0)), np.sqrt((s + 1.0) / 2.0) / s


class TorsoProblem:
    """The torso fit's residuals and Jacobian over ``n`` frames and ``k`` torso blocks.

    uv (n, k, 2) px (0 where unseen); blocks (n, k, 3) model-frame block-minus-joint
    vectors; w_across, w_up (n, k) the blocks' weights (0 where unseen); dims_basis (k, 3,
    nd + 1) the model's joints' derivative by every dimension (the model is linear in them)
    with the spine first; spine the held spine; dims_img, sig_dims (nd,) the dimensions'
    prior; R_base (3, 3); up (3,) the world's up; lean_sigma (forward, back, side);
    facing_margin and n_front (n,) the facing prior's margin and weights; w_rot, w_lin the
    accelerations' weights; sight (n, 3) the level lines of sight, w_sight the weight of each
    frame's acceleration along them and w_planted (n - 1,) that of the velocity between two
    frames (0 where the feet do not both stand still; none without ``sight``).
    """

    def __init__(
        self,
        uv: np.ndarray,
        blocks: np.ndarray,
        w_across: np.ndarray,
        w_up: np.ndarray,
        camera: tuple[float, float, float],
        dims_basis: np.ndarray,
        spine: float,
        dims_img: np.ndarray,
        sig_dims: np.ndarray,
        R_base: np.ndarray,
        up: np.ndarray,
        lean_sigma: tuple[float, float, float],
        facing_margin: float,
        n_front: np.ndarray,
        w_rot: float,
        w_lin: float,
        sight: np.ndarray | None = None,
        w_sight: np.ndarray | float = 0.0,
        w_planted: np.ndarray | None = None,
    ) -> None:
        self.uv, self.blocks = uv, blocks
        self.w_across, self.w_up = w_across, w_up
        self.f, self.cx, self.cy = camera
        self.M = dims_basis
        self.spine = spine
        self.dims_img, self.sig_dims = dims_img, sig_dims
        self.R_base, self.up = R_base, up
        self.lean_sigma = lean_sigma
        self.facing_margin, self.n_front = facing_margin, n_front
        self.w_acc = np.array([w_rot] * 3 + [w_lin] * 3)
        self.n, self.k = uv.shape[:2]
        self.nd = dims_basis.shape[-1] - 1
        self.n_var = self.nd + 6 * self.n
        self._acc = _acceleration_matrix(self.n, self.nd, self.w_acc)
        on = sight is not None and self.n >= 3 and np.any(np.asarray(w_sight) > 0)
        self.sight = np.asarray(sight, dtype=float) if sight is not None else np.zeros((self.n, 3))
        self.w_sight = (
            np.broadcast_to(np.asarray(w_sight, dtype=float), (self.n,))[1:-1] if on else None
        )
        # the frame pairs (f, f + 1) whose velocity along the line of sight is held
        wp = np.zeros(max(self.n - 1, 0)) if w_planted is None else np.asarray(w_planted, float)
        self._planted = np.flatnonzero(wp > 0) if sight is not None else np.zeros(0, np.int64)
        self.w_planted = wp[self._planted]
        self._structure()

    @property
    def n_reproj(self) -> int:
        """The number of reprojection residuals (first in the vector)."""
        return self.n * self.k * 2

    def unpack(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(all dimensions with the spine, (n, 3, 3) rotations, (n, 6) poses)."""
        dims = np.concatenate([[self.spine], x[: self.nd]])
        poses = x[self.nd :].reshape(self.n, 6)
        R = Rotation.from_rotvec(poses[:, :3]).as_matrix() @ self.R_base
        return dims, R, poses

    def _blocks_camera(self, dims: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:
        model = self.M @ dims  # (k, 3)
        return np.einsum("fab,fjb->fja", R, model + self.blocks) + t[:, None]

    def _image_up(self, p: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The trunk's up in the image at every block, unit and raw (n, k, 2)."""
        a = p + UP_STEP_M * R[:, None, :, 1]
        raw = a[..., :2] / np.maximum(a[..., 2:3], 1e-3) - p[..., :2] / np.maximum(
            p[..., 2:3], 1e-3
        )
        return raw / (np.linalg.norm(raw, axis=-1, keepdims=True) + 1e-12), raw

    def _reprojection(
        self, x: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(rotations, poses, camera-frame blocks p, pixel residuals r, image up e and its
        raw length) of the unknowns ``x``."""
        dims, R, poses = self.unpack(x)
        p = self._blocks_camera(dims, R, poses[:, 3:])
        z = np.maximum(p[..., 2], 1e-3)
        r = np.stack(
            [self.cx + self.f * p[..., 0] / z - self.uv[..., 0],
             self.cy + self.f * p[..., 1] / z - self.uv[..., 1]],
            -1,
        )  # fmt: skip
        e, raw = self._image_up(p, R)
        return R, poses, p, r, e, raw

    def residuals(self, x: np.ndarray) -> np.ndarray:
        R, poses, _, r, e, _ = self._reprojection(x)
        along = np.sum(r * e, axis=-1)
        across = r[..., 0] * e[..., 1] - r[..., 1] * e[..., 0]
        out = [np.stack([across * self.w_across, along * self.w_up], axis=-1).ravel()]
        out.append(self._lean(R)[0].ravel())
        out.append(self._facing(R, poses[:, 3:])[0])
        out.append((x[: self.nd] - self.dims_img) / self.sig_dims)
        out.append(self._acc @ x)
        out.append(self._along_sight(poses[:, 3:])[0])
        out.append(self._planted_rows(poses[:, 3:])[0])
        return np.concatenate(out)

    def _along_sight(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(n - 2,) the translation's acceleration along the level line of sight, soft-L1,
        and its (n - 2, 9) derivative by the three frames' translations."""
        if self.w_sight is None:
            return np.zeros(0), np.zeros((0, 9))
        d = self.sight[1:-1]
        a = np.sum(d * (t[:-2] - 2.0 * t[1:-1] + t[2:]), axis=-1) * self.w_sight
        g, dg = _soft_l1(a)
        coef = np.array([1.0, -2.0, 1.0])[None, :, None] * d[:, None, :]  # (n - 2, 3, 3)
        return g, (coef * (self.w_sight * dg)[:, None, None]).reshape(-1, 9)

    def _planted_rows(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The translation's velocity along the level line of sight between the frames of each
        pair whose feet stand still, soft-L1, and its (pairs, 6) derivative by the two frames'
        translations."""
        i = self._planted
        if not i.size:
            return np.zeros(0), np.zeros((0, 6))
        d = self.sight[i]
        v = np.sum(d * (t[i + 1] - t[i]), axis=-1) * self.w_planted
        g, dg = _soft_l1(v)
        coef = (self.w_planted * dg)[:, None] * d
        return g, np.concatenate([-coef, coef], axis=1)

    def _lean(self, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(n, 2) lean residuals and their (n, 2, 3) derivative by the frame's rotation
        vector (times J_l, applied by the caller)."""
        up, sig = self.up, self.lean_sigma
        u, w = R[:, :, 1], R[:, :, 2]
        proj = np.eye(3) - np.outer(up, up)
        tilt = u @ proj
        wr = w @ proj
        L = np.linalg.norm(wr, axis=-1, keepdims=True) + 1e-9
        wh = wr / L
        side_dir = np.cross(up, wh)
        fwd = np.sum(tilt * wh, axis=-1)
        side = np.sum(tilt * side_dir, axis=-1)
        s_f = np.where(fwd > 0, 1.0 / sig[0], 1.0 / sig[1])
        g, dg = _soft_l1(np.column_stack([fwd * s_f, side / sig[2]]))
        # derivatives by a small rotation d of the frame (before J_l): da = -[a]x d
        du, dw = -_skew(u), -_skew(w)
        dtilt = proj @ du
        dwh = (np.eye(3) - wh[:, :, None] * wh[:, None, :]) @ (proj @ dw) / L[:, :, None]
        dfwd = np.einsum("fa,fab->fb", wh, dtilt) + np.einsum("fa,fab->fb", tilt, dwh)
        dside = np.einsum("fa,fab->fb", side_dir, dtilt) + np.einsum(
            "fa,fab->fb", tilt, _skew(up) @ dwh
        )
        d = np.stack([dfwd * s_f[:, None], dside / sig[2]], axis=1) * dg[:, :, None]
        return g, d

    def _facing(self, R: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(n,) facing residuals, and their derivatives (n, 3) by a small rotation and by the
        translation."""
        w = R[:, :, 2]
        tn = np.linalg.norm(t, axis=-1, keepdims=True)
        c = t / tn
        facing = -np.sum(w * c, axis=-1)
        scale = self.n_front / 0.1
        active = self.facing_margin - facing > 0
        res = scale * np.maximum(0.0, self.facing_margin - facing)
        # d facing / d rot = -c . (-[w]x) = c . [w]x ; d facing / dt = -(w - (w.c) c) / |t|
        d_rot = np.einsum("fa,fab->fb", c, _skew(w))
        d_t = -(w - np.sum(w * c, axis=-1, keepdims=True) * c) / tn
        g = np.where(active, -scale, 0.0)[:, None]
        return res, g * d_rot, g * d_t

    def jacobian(self, x: np.ndarray) -> sp.csr_matrix:
        n, k, nd = self.n, self.k, self.nd
        R, poses, p, r, e, raw = self._reprojection(x)
        Jl = left_jacobian(poses[:, :3])
        t = poses[:, 3:]
        # dp by (dims but the spine, rotation, translation): (n, k, 3, nd + 6)
        dp = np.zeros((n, k, 3, nd + 6))
        dp[..., :nd] = np.einsum("fab,jbd->fjad", R, self.M[..., 1:])
        dp[..., nd : nd + 3] = -_skew(p - t[:, None]) @ Jl[:, None]
        dp[..., nd + 3 :] = np.eye(3)
        du = np.zeros((n, 3, nd + 6))
        du[..., nd : nd + 3] = -_skew(R[:, :, 1]) @ Jl
        Jp = _projection_jacobian(p)
        dr = self.f * (Jp @ dp)  # (n, k, 2, nd + 6)
        a = p + UP_STEP_M * R[:, None, :, 1]
        draw = _projection_jacobian(a) @ (dp + UP_STEP_M * du[:, None]) - Jp @ dp
        norm = np.linalg.norm(raw, axis=-1) + 1e-12
        de = (np.eye(2) - e[..., :, None] * e[..., None, :]) @ draw / norm[..., None, None]
        d_along = np.einsum("fja,fjad->fjd", e, dr) + np.einsum("fja,fjad->fjd", r, de)
        d_across = (
            dr[..., 0, :] * e[..., 1, None]
            + r[..., 0, None] * de[..., 1, :]
            - dr[..., 1, :] * e[..., 0, None]
            - r[..., 1, None] * de[..., 0, :]
        )
        d_rep = np.stack(
            [d_across * self.w_across[..., None], d_along * self.w_up[..., None]], axis=2
        )  # (n, k, 2, nd + 6)
        _, d_lean = self._lean(R)
        _, f_rot, f_t = self._facing(R, t)
        d_face = np.concatenate([np.einsum("fa,fab->fb", f_rot, Jl), f_t], axis=1)
        data = np.concatenate(
            [
                d_rep.ravel(),
                (d_lean @ Jl).ravel(),
                d_face.ravel(),
                self._tail,
                self._along_sight(t)[1].ravel(),
                self._planted_rows(t)[1].ravel(),
            ]
        )  # the order of :meth:`_structure`'s entries
        return sp.csr_matrix((data, self._indices, self._indptr), shape=self._shape)

    def _structure(self) -> None:
        """The Jacobian's sparsity in CSR order (rows in order, each row's columns
        ascending), built once; the constant rows' values with it."""
        n, k, nd = self.n, self.k, self.nd
        pose_cols = nd + 6 * np.arange(n)[:, None] + np.arange(6)  # (n, 6)
        rep = np.concatenate([np.broadcast_to(np.arange(nd), (n, nd)), pose_cols], axis=1)
        acc = self._acc.tocsr()
        acc.sort_indices()
        sight = self._sight_frames()
        cols = [
            np.broadcast_to(rep[:, None, None, :], (n, k, 2, nd + 6)).ravel(),  # reprojection
            np.broadcast_to(pose_cols[:, None, :3], (n, 2, 3)).ravel(),  # lean: rotation
            pose_cols.ravel(),  # facing: rotation and translation
            np.arange(nd),  # the dimensions' prior
            acc.indices,
            pose_cols[sight, 3:].ravel(),  # along the sight: translations
            pose_cols[self._planted[:, None] + np.arange(2), 3:].ravel(),  # feet still
        ]
        per_row = np.concatenate(
            [
                np.full(n * k * 2, nd + 6),
                np.full(2 * n, 3),
                np.full(n, 6),
                np.ones(nd, dtype=np.int64),
                np.diff(acc.indptr),
                np.full(len(sight), 9),
                np.full(self._planted.size, 6),
            ]
        )
        self._indices = np.concatenate(cols).astype(np.int32)
        self._indptr = np.concatenate([[0], np.cumsum(per_row)]).astype(np.int32)
        self._tail = np.concatenate([1.0 / self.sig_dims, acc.data])
        self._shape = (per_row.size, self.n_var)

    def _sight_frames(self) -> np.ndarray:
        """(n - 2, 3) each along-sight row's three frames (none without the prior)."""
        if self.w_sight is None:
            return np.zeros((0, 3), dtype=np.int64)
        return np.arange(self.n - 2)[:, None] + np.arange(3)

    def pattern(self, x: np.ndarray) -> sp.csr_matrix:
        """Which unknowns each residual depends on (for finite differences, to check)."""
        J = self.jacobian(x)
        J.data[:] = 1.0
        return J


def level_sight(t: np.ndarray, up: np.ndarray) -> np.ndarray:
    """(F, 3) unit lines of sight to the points ``t`` (F, 3), camera frame, made level (their
    component along the world's ``up`` removed), so that a hop's or a squat's vertical
    acceleration does not count along them."""
    u = np.asarray(up, dtype=float) / np.linalg.norm(up)
    d = t - np.outer(t @ u, u)
    return d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-9)


def sight_weight(
    xy: np.ndarray,
    weight: np.ndarray,
    fps: float,
    spine_m: float,
    floor: float,
    hop_share: float,
) -> np.ndarray:
    """(F,) the weight of each frame's acceleration along the level line of sight: fps² over
    its standard deviation, ``floor`` m/s² or ``hop_share`` of the pelvis's vertical
    acceleration in the image where that is larger, the largest within a quarter of a second
    either side (:class:`tbha_core.torso.TorsoSettings`); 0 everywhere when ``floor`` is 0.

    xy (F, 16, 2) gap-filled px, weight (F, 16) > 0 where observed; the image is put in
    metres by the hip-to-neck distance ``spine_m``, measured where it is longest (upright).
    """
    n = xy.shape[0]
    if floor <= 0:
        return np.zeros(n)
    window = 2 * int(round(0.15 * fps)) + 1
    sigma = np.full(n, float(floor))
    spine_px = _spine_px(xy, weight)
    if n >= window and spine_px is not None:
        metres = spine_m / max(spine_px, 1e-9)
        acc = np.abs(savgol_filter(xy[:, INDEX["hip"], 1], window, 2, deriv=2)) * fps**2 * metres
        near = maximum_filter1d(acc, 2 * int(round(0.25 * fps)) + 1)
        sigma = np.maximum(sigma, hop_share * near)
    return fps**2 / sigma


def _spine_px(xy: np.ndarray, weight: np.ndarray) -> float | None:
    """The hip-to-neck distance in the image where it is longest (the 90th percentile over
    the frames where both blocks are observed), pixels; None with fewer than 3 such frames."""
    hip, neck = INDEX["hip"], INDEX["neck"]
    ok = (weight[:, hip] > 0) & (weight[:, neck] > 0)
    if ok.sum() < 3:
        return None
    return float(np.percentile(np.linalg.norm(xy[ok, neck] - xy[ok, hip], axis=-1), 90.0))


def planted_weight(
    xy: np.ndarray, weight: np.ndarray, fps: float, sigma_ms: float, speed: float
) -> np.ndarray:
    """(F - 1,) the weight (fps over ``sigma_ms``) of the velocity along the line of sight
    between frames f and f + 1 where both feet stand still in the image, 0 elsewhere (or
    everywhere when ``sigma_ms`` is 0).

    A foot stands still when its block moves less than ``speed`` hip-to-neck lengths a
    second (the spine measured where it is longest; the speed fitted over a fifth of a
    second either side, so that the tracker's jitter does not count) through a fifth of a
    second either side, and both feet's blocks are observed there (weight > 0 in xy
    (F, 16, 2), gap-filled px).
    """
    n = xy.shape[0]
    out = np.zeros(max(n - 1, 0))
    window = 2 * int(round(0.2 * fps)) + 1
    spine_px = _spine_px(xy, weight)
    if sigma_ms <= 0 or n < window or spine_px is None:
        return out
    feet = [INDEX["r_foot"], INDEX["l_foot"]]
    velocity = savgol_filter(xy[:, feet], window, 2, deriv=1, axis=0)  # px a frame
    step = np.linalg.norm(velocity, axis=-1).max(axis=1)
    step[~np.all(weight[:, feet] > 0, axis=1)] = np.inf
    moving = maximum_filter1d(step, window)
    still = moving < speed * spine_px / fps
    out[still[1:] & still[:-1]] = fps / sigma_ms
    return out


def _acceleration_matrix(n: int, nd: int, w: np.ndarray) -> sp.csr_matrix:
    """((n - 2) * 6, nd + 6 n) the poses' weighted second differences (none under 3 frames)."""
    if n < 3:
        return sp.csr_matrix((0, nd + 6 * n))
    second = sp.diags([1.0, -2.0, 1.0], [0, 1, 2], shape=(n - 2, n))
    acc = sp.kron(second, sp.diags(w), format="csr")
    return sp.hstack([sp.csr_matrix((acc.shape[0], nd)), acc], format="csr")
