"""Whole-clip refinement: every frame at once by sparse least squares (ours).

Unknowns: the 16 joints of every frame (camera frame, metres), the shared bone lengths (mirror
bones equal), the rigid torso distances and optionally the focal length. Residuals, each
divided by its standard deviation:

- reprojection of every observed joint (pixels, weighted by the tracker's confidence);
- every bone in every frame against its one length, and the key triangle and pelvis width;
- the joints' acceleration (second difference over frames), which fills gaps and smooths the
  depth that one camera sees badly;
- the joint limits of :mod:`tbha_core.limits`;
- where an elbow has gone unseen for long (its block turned away: the arm held bent, as in a
  guard), the shoulder-to-hand distance near that of a right-angled elbow; nothing else in
  the clip says how far the hand reaches toward the camera there, and the straight arm that
  the depth roots give without the elbow was the worst guess (a guard's hands 0.26 m too
  near the camera);
- a weak preference for straighter knees: a standing leg fits its image almost as well with
  the knee bent forward and the foot a little back, and nothing else here tells them apart;
  on the rendered clips straight standing knees came out bent 18-27° (the median; 15-19°
  from the joints' true 2D with the true camera), with it 8-15°;
- weak priors: bone lengths near their initial estimate, the focal length near the
  calibration's; and one gauge: the skeleton's span equals the one the user's height gives
  (with one camera, scaling everything about the camera centre changes no pixel).

``scipy.optimize.least_squares`` (trust-region reflective, LSMR steps, a robust loss) solves
it with an analytic sparse Jacobian whose pattern is fixed (``jac_sparsity``): each residual
touches at most a few joints of at most three frames, so a minute of video stays sparse.
"""

from __future__ import annotations

import contextlib
import logging
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.optimize import least_squares

from tbha_core.bones import (
    BONE_GROUP,
    N_BONE_GROUPS,
    N_RIGID_GROUPS,
    RIGID_GROUP,
    RIGID_PAIRS,
    span,
    span_weights,
)
from tbha_core.limits import LIMIT_JOINTS, N_LIMITS, limit_violations
from tbha_core.lsq import data_only_loss
from tbha_core.skeleton import BONES, INDEX, N_JOINTS

log = logging.getLogger(__name__)

try:  # LSMR's vector sums thrash when BLAS threads compete for a busy CPU: keep it to one
    from threadpoolctl import threadpool_limits
except ImportError:  # pragma: no cover - optional
    threadpool_limits = None

_BONE_PARENT = np.array([p for p, _ in BONES])
_BONE_CHILD = np.array([c for _, c in BONES])
_BONE_GID = np.array([BONE_GROUP[c] for _, c in BONES])
_RIGID_A = np.array([a for a, _ in RIGID_PAIRS])
_RIGID_B = np.array([b for _, b in RIGID_PAIRS])
_RIGID_GID = np.array(RIGID_GROUP)
#: Extremities accelerate more than the torso (m/s²).
_LIMB_JOINTS = ("head", "r_elbow", "l_elbow", "r_knee", "l_knee")
_END_JOINTS = ("r_hand", "l_hand", "r_foot", "l_foot")
#: (hip joint, knee, foot) of the right and left leg, for the knees' straightness.
_KNEES = tuple(tuple(INDEX[f"{s}_{j}"] for j in ("hip", "knee", "foot")) for s in "rl")
#: (shoulder, elbow, hand) of the right and left arm, for the reach of an unseen elbow.
_ARMS = tuple(tuple(INDEX[f"{side}_{j}"] for j in ("shoulder", "elbow", "hand")) for side in "rl")


@dataclass(frozen=True, slots=True)
class RefineSettings:
    """Standard deviations of the residuals and solver settings.

    sigma_px:       reprojection, pixels (of a confidence-1 point).
    sigma_bone_m:   a bone against its length.
    sigma_rigid_m:  key-triangle sides and pelvis width.
    accel_ms2:      typical acceleration of torso, limb and end joints (m/s²).
    sigma_limit:    joint-limit violation (dimensionless, see limits).
    prior_rel:      bone lengths against their initial estimate (relative).
    focal_prior_rel: focal length against the calibration's (relative).
    sigma_knee_bend: a knee's bend, as 1 - cos of its angle (0.05: 18°; 0: no such prior).
    sigma_reach_m:  shoulder-to-hand distance of an arm whose elbow is unseen, against that of
                    an elbow bent by ``unseen_flexion_deg`` (metres); 0 leaves it out.
    loss, f_scale:  robust loss of ``least_squares`` and its scale (in standard deviations).
    max_nfev:       iteration limit.
    jacobian:       ``"analytic"`` (sparse, exact) or ``"finite-difference"`` (scipy's sparse
                    differencing over ``jac_sparsity``; slower, for checking).
    """

    sigma_px: float = 1.0
    sigma_bone_m: float = 0.004
    sigma_rigid_m: float = 0.01
    accel_ms2: tuple[float, float, float] = (4.0, 10.0, 15.0)
    sigma_limit: float = 0.05
    prior_rel: float = 0.05
    focal_prior_rel: float = 0.15
    sigma_reach_m: float = 0.05
    sigma_knee_bend: float = 0.05
    unseen_flexion_deg: float = 90.0
    loss: str = "huber"
    f_scale: float = 3.0
    max_nfev: int = 20
    jacobian: str = "analytic"
    lsmr_maxiter: int | None = None
    lsmr_tol: float = 1e-3
    ray_parameters: bool = True


@dataclass(frozen=True, slots=True)
class RefineResult:
    """points (F, 16, 3) camera frame; groups (N_BONE_GROUPS,) and rigid (N_RIGID_GROUPS,)
    metres; f pixels; cost (final 0.5·Σρ); initial_cost; nfev; seconds."""

    points: np.ndarray
    groups: np.ndarray
    rigid: np.ndarray
    f: float
    cost: float
    initial_cost: float
    nfev: int
    seconds: float
    rms_px: float


class _Problem:
    """Residuals and their sparse Jacobian for one clip (pattern fixed at construction)."""

    def __init__(
        self,
        uv: np.ndarray,
        weight: np.ndarray,
        f0: float,
        cx: float,
        cy: float,
        fps: float,
        groups0: np.ndarray,
        span0: float,
        settings: RefineSettings,
        refine_focal: bool,
        reach: np.ndarray | None = None,
    ) -> None:
        self.n = uv.shape[0]
        self.s = settings
        self.f0, self.cx, self.cy = f0, cx, cy
        self.refine_focal = refine_focal
        self.groups0, self.span0 = groups0, span0
        obs = (weight > 0) & np.all(np.isfinite(uv), axis=-1)
        self.obs_f, self.obs_j = np.nonzero(obs)
        self.obs_uv = uv[self.obs_f, self.obs_j]
        self.obs_w = np.sqrt(weight[self.obs_f, self.obs_j]) / settings.sigma_px
        acc = np.full(N_JOINTS, settings.accel_ms2[0])
        acc[[INDEX[j] for j in _LIMB_JOINTS]] = settings.accel_ms2[1]
        acc[[INDEX[j] for j in _END_JOINTS]] = settings.accel_ms2[2]
        self.acc_w = fps**2 / acc  # 1 / (a dt²)
        # the reach priors: (frame, arm) pairs and each arm's distance at the assumed bend
        on = np.zeros((self.n, 2), dtype=bool) if reach is None else np.asarray(reach, bool)
        self.reach_f, self.reach_arm = np.nonzero(on)
        arms = np.array(_ARMS)
        group = np.asarray(BONE_GROUP)
        upper, fore = groups0[group[arms[:, 1]]], groups0[group[arms[:, 2]]]
        self.reach_upper, self.reach_fore = upper[self.reach_arm], fore[self.reach_arm]
        bend = np.cos(np.radians(settings.unseen_flexion_deg))
        self.reach_d = np.sqrt(upper**2 + fore**2 + 2 * upper * fore * bend)[self.reach_arm]
        self.reach_s, self.reach_h = arms[self.reach_arm, 0], arms[self.reach_arm, 2]
        self.nx = self.n * N_JOINTS * 3
        self.i_groups = self.nx
        self.i_rigid = self.i_groups + N_BONE_GROUPS
        self.i_focal = self.i_rigid + N_RIGID_GROUPS
        self.n_var = self.i_focal + (1 if refine_focal else 0)
        self._build_pattern()

    # ---- variable layout -------------------------------------------------------------
    def col(self, f: np.ndarray, j: np.ndarray | int, axis: int) -> np.ndarray:
        return (np.asarray(f) * N_JOINTS + np.asarray(j)) * 3 + axis

    def unpack(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        P = x[: self.nx].reshape(self.n, N_JOINTS, 3)
        if self.s.ray_parameters:  # (a, b, z) -> z * (a, b, 1) * (f0 / f, f0 / f, 1)
            P = np.concatenate([P[..., :2] * P[..., 2:3] * self._shrink(x), P[..., 2:3]], axis=-1)
        g = x[self.i_groups : self.i_rigid]
        r = x[self.i_rigid : self.i_focal]
        f = self.f0 * float(np.exp(x[self.i_focal])) if self.refine_focal else self.f0
        return P, g, r, f

    def pack(self, P: np.ndarray, g: np.ndarray, r: np.ndarray) -> np.ndarray:
        if self.s.ray_parameters:
            P = np.concatenate([P[..., :2] / P[..., 2:3], P[..., 2:3]], axis=-1)
        parts = [P.ravel(), g, r] + ([np.zeros(1)] if self.refine_focal else [])
        return np.concatenate(parts)

    # ---- pattern ------------------------------------------------------------------------
    def _build_pattern(self) -> None:
        n, rows, cols = self.n, [], []
        r0 = 0
        # reprojection: 2 rows per observation, each on x|y and z (+ focal)
        k = np.arange(self.obs_f.size)
        for a in range(2):
            for axis in (a, 2):
                rows.append(r0 + 2 * k + a)
                cols.append(self.col(self.obs_f, self.obs_j, axis))
            if self.refine_focal:
                rows.append(r0 + 2 * k + a)
                cols.append(np.full(k.size, self.i_focal))
        self.r_reproj = r0
        r0 += 2 * k.size
        # bones: F x 15 rows on 6 coordinates + the group length
        f_idx = np.repeat(np.arange(n), len(BONES))
        b_idx = np.tile(np.arange(len(BONES)), n)
        rr = r0 + np.arange(f_idx.size)
        for axis in range(3):
            rows += [rr, rr]
            cols += [
                self.col(f_idx, _BONE_CHILD[b_idx], axis),
                self.col(f_idx, _BONE_PARENT[b_idx], axis),
            ]
        rows.append(rr)
        cols.append(self.i_groups + _BONE_GID[b_idx])
        self.r_bones = r0
        r0 += rr.size
        # rigid distances
        f_idx = np.repeat(np.arange(n), len(RIGID_PAIRS))
        q_idx = np.tile(np.arange(len(RIGID_PAIRS)), n)
        rr = r0 + np.arange(f_idx.size)
        for axis in range(3):
            rows += [rr, rr]
            cols += [self.col(f_idx, _RIGID_A[q_idx], axis), self.col(f_idx, _RIGID_B[q_idx], axis)]
        rows.append(rr)
        cols.append(self.i_rigid + _RIGID_GID[q_idx])
        self.r_rigid = r0
        r0 += rr.size
        # accelerations: (F-2) x 16 x 3 rows, 3 columns each
        self.r_acc = r0
        if n >= 3:
            tt, jj, aa = np.meshgrid(
                np.arange(1, n - 1), np.arange(N_JOINTS), np.arange(3), indexing="ij"
            )
            rr = r0 + np.arange(tt.size)
            for dt in (-1, 0, 1):
                rows.append(rr)
                cols.append(self.col(tt.ravel() + dt, jj.ravel(), aa.ravel()))  # type: ignore[arg-type]
            r0 += tt.size
        # joint limits: F x N_LIMITS rows on their joints
        self.r_lim = r0
        for lim, joints in enumerate(LIMIT_JOINTS):
            rr = r0 + np.arange(n) * N_LIMITS + lim
            for jt in joints:
                for axis in range(3):
                    rows.append(rr)
                    cols.append(self.col(np.arange(n), jt, axis))
        r0 += n * N_LIMITS
        # reach of the arms whose elbow is unseen: one row on the shoulder and the hand
        self.r_reach = r0
        rr = r0 + np.arange(self.reach_f.size)
        for jt in (self.reach_h, self.reach_s):
            for axis in range(3):
                rows.append(rr)
                cols.append(self.col(self.reach_f, jt, axis))
        r0 += rr.size
        # straighter knees: one row per knee and frame on its hip joint, knee and foot
        self.r_knee = r0
        knees = _KNEES if self.s.sigma_knee_bend > 0 else ()
        for kn, chain in enumerate(knees):
            rr = r0 + np.arange(n) * len(knees) + kn
            for jt in chain:
                for axis in range(3):
                    rows.append(rr)
                    cols.append(self.col(np.arange(n), jt, axis))
        r0 += n * len(knees)
        # priors: bone groups, the span gauge, the focal length
        self.r_prior = r0
        rows.append(r0 + np.arange(N_BONE_GROUPS))
        cols.append(self.i_groups + np.arange(N_BONE_GROUPS))
        r0 += N_BONE_GROUPS
        self.r_span = r0
        rows.append(np.full(N_BONE_GROUPS, r0))
        cols.append(self.i_groups + np.arange(N_BONE_GROUPS))
        r0 += 1
        if self.refine_focal:
            rows.append(np.array([r0]))
            cols.append(np.array([self.i_focal]))
            r0 += 1
        self.n_res = r0
        self.rows = np.concatenate(rows).astype(np.int64)
        self.cols = np.concatenate(cols).astype(np.int64)
        pattern = sp.csr_matrix(
            (np.arange(1, self.rows.size + 1, dtype=np.float64), (self.rows, self.cols)),
            shape=(self.n_res, self.n_var),
        )
        self.pattern = pattern
        self.perm = pattern.data.astype(np.int64) - 1  # csr slot -> our data order

    # ---- residuals and Jacobian ------------------------------------------------------------
    def residuals(self, x: np.ndarray) -> np.ndarray:
        P, g, r, f = self.unpack(x)
        s, out = self.s, []
        Q = P[self.obs_f, self.obs_j]
        z = Q[:, 2]
        pu = self.cx + f * Q[:, 0] / z
        pv = self.cy + f * Q[:, 1] / z
        res = (
            np.stack([pu - self.obs_uv[:, 0], pv - self.obs_uv[:, 1]], axis=1) * self.obs_w[:, None]
        )
        out.append(res.ravel())
        d = P[:, _BONE_CHILD] - P[:, _BONE_PARENT]
        out.append(((np.linalg.norm(d, axis=-1) - g[_BONE_GID]) / s.sigma_bone_m).ravel())
        d = P[:, _RIGID_A] - P[:, _RIGID_B]
        out.append(((np.linalg.norm(d, axis=-1) - r[_RIGID_GID]) / s.sigma_rigid_m).ravel())
        if self.n >= 3:
            acc = (P[2:] - 2 * P[1:-1] + P[:-2]) * self.acc_w[None, :, None]
            out.append(acc.ravel())
        out.append((limit_violations(P) / s.sigma_limit).ravel())
        d = P[self.reach_f, self.reach_h] - P[self.reach_f, self.reach_s]
        out.append((np.linalg.norm(d, axis=-1) - self.reach_d) / s.sigma_reach_m)
        out.append(self._knees(P)[0].ravel())
        out.append((g - self.groups0) / (s.prior_rel * self.groups0))
        out.append(np.array([(span(g) - self.span0) / (1e-3 * self.span0)]))
        if self.refine_focal:
            out.append(np.array([x[self.i_focal] / s.focal_prior_rel]))
        return np.concatenate(out)

    def jacobian(self, x: np.ndarray) -> sp.csr_matrix:
        P, g, r, f = self.unpack(x)
        s, data = self.s, []
        Q = P[self.obs_f, self.obs_j]
        z = Q[:, 2]
        w = self.obs_w
        for a in range(2):
            data.append(w * f / z)
            data.append(-w * f * Q[:, a] / z**2)
            if self.refine_focal:
                data.append(w * f * Q[:, a] / z)
        for child, parent, sigma in (
            (_BONE_CHILD, _BONE_PARENT, s.sigma_bone_m),
            (_RIGID_A, _RIGID_B, s.sigma_rigid_m),
        ):
            d = P[:, child] - P[:, parent]
            u = d / (np.linalg.norm(d, axis=-1, keepdims=True) + 1e-12) / sigma
            for axis in range(3):
                data += [u[..., axis].ravel(), -u[..., axis].ravel()]
            data.append(np.full(u.shape[0] * u.shape[1], -1.0 / sigma))
        if self.n >= 3:
            wa = np.broadcast_to(self.acc_w[None, :, None], (self.n - 2, N_JOINTS, 3)).ravel()
            data += [wa, -2 * wa, wa]
        data += self._limit_jacobian(P)
        d = P[self.reach_f, self.reach_h] - P[self.reach_f, self.reach_s]
        u = d / (np.linalg.norm(d, axis=-1, keepdims=True) + 1e-12) / s.sigma_reach_m
        data += [u[:, axis] for axis in range(3)] + [-u[:, axis] for axis in range(3)]
        data += self._knees(P)[1]
        data.append(1.0 / (s.prior_rel * self.groups0))
        data.append(span_weights() / (1e-3 * self.span0))
        if self.refine_focal:
            data.append(np.array([1.0 / s.focal_prior_rel]))
        vals = np.concatenate(data)
        J = self.pattern.copy()
        J.data = vals[self.perm]
        if self.s.ray_parameters:
            J = J @ self._ray_chain(x)
        return J

    def _knees(self, P: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
        """(F, 2) each knee's 1 - cos of its bend over ``sigma_knee_bend``, and the derivative's
        columns in :meth:`_build_pattern`'s order (per knee: hip joint, knee, foot; x, y, z)."""
        sigma = self.s.sigma_knee_bend
        if sigma <= 0:
            return np.zeros((self.n, 0)), []
        res, cols = [], []
        for a, m, b in _KNEES:
            u, v = P[:, m] - P[:, a], P[:, b] - P[:, m]
            nu = np.linalg.norm(u, axis=-1, keepdims=True) + 1e-12
            nv = np.linalg.norm(v, axis=-1, keepdims=True) + 1e-12
            uh, vh = u / nu, v / nv
            c = np.sum(uh * vh, axis=-1, keepdims=True)
            res.append((1.0 - c[:, 0]) / sigma)
            d_u = -(vh - c * uh) / nu / sigma  # d res / d u
            d_v = -(uh - c * vh) / nv / sigma
            for d in (-d_u, d_u - d_v, d_v):  # by the hip joint, the knee, the foot
                cols += [d[:, axis] for axis in range(3)]
        return np.stack(res, axis=-1), cols

    def _shrink(self, x: np.ndarray) -> float:
        """f0 / f: with the focal length refined, the ray parameters (a, b) are image
        coordinates over f0, so a new focal length keeps every pixel and moves the joints
        sideways instead (it then shows only through the bones, the smoothness and the
        limits, which is where one camera can see it)."""
        return float(np.exp(-x[self.i_focal])) if self.refine_focal else 1.0

    def _ray_chain(self, x: np.ndarray) -> sp.csr_matrix:
        """d P / d (a, b, z): per joint [[zs, 0, as], [0, zs, bs], [0, 0, 1]] with s = f0 / f,
        and d P / d log f = (-Px, -Py, 0); identity elsewhere."""
        th = x[: self.nx].reshape(-1, 3)
        a, b, z = th[:, 0], th[:, 1], th[:, 2]
        sh = self._shrink(x)
        base = 3 * np.arange(th.shape[0])
        rows = [base, base, base + 1, base + 1, base + 2]
        cols = [base, base + 2, base + 1, base + 2, base + 2]
        vals = [z * sh, a * sh, z * sh, b * sh, np.ones_like(z)]
        if self.refine_focal:
            rows += [base, base + 1]
            cols += [np.full(base.size, self.i_focal)] * 2
            vals += [-a * z * sh, -b * z * sh]
        g = np.arange(self.nx, self.n_var)
        rows.append(g)
        cols.append(g)
        vals.append(np.ones(g.size))
        return sp.csr_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
            shape=(self.n_var, self.n_var),
        )

    def _limit_jacobian(self, P: np.ndarray, h: float = 1e-7) -> list[np.ndarray]:
        """Forward differences of the limit violations, only in frames where a limit is active
        (elsewhere a violation is 0 and so is its gradient)."""
        base = limit_violations(P)
        active = np.flatnonzero(np.any(base > 0, axis=1))
        grads: dict[tuple[int, int], np.ndarray] = {}
        if active.size:
            Pa, ba = P[active], base[active]
            for jj in sorted({j for js in LIMIT_JOINTS for j in js}):
                for axis in range(3):
                    Pp = Pa.copy()
                    Pp[:, jj, axis] += h
                    grads[(jj, axis)] = (limit_violations(Pp) - ba) / (h * self.s.sigma_limit)
        out = []
        for lim, joints in enumerate(LIMIT_JOINTS):
            for jj in joints:
                for axis in range(3):
                    col = np.zeros(self.n)
                    if active.size:
                        col[active] = grads[(jj, axis)][:, lim]
                    out.append(col)
        return out


def refine_clip(
    points0: np.ndarray,
    uv: np.ndarray,
    weight: np.ndarray,
    *,
    f: float,
    cx: float,
    cy: float,
    fps: float,
    groups0: np.ndarray,
    rigid0: np.ndarray,
    span0: float,
    refine_focal: bool = False,
    settings: RefineSettings = RefineSettings(),
    reach: np.ndarray | None = None,
) -> RefineResult:
    """Refine all frames together from ``points0`` (F, 16, 3) camera frame, no NaN.

    uv (F, 16, 2) px (NaN where missing); weight (F, 16) the tracker's confidence (0 where
    missing or filled in); groups0, rigid0 the initial shared lengths; span0 the gauge.
    reach (F, 2) bool: the frames where the right and the left arm's shoulder-to-hand
    distance is held near a bent elbow's (its elbow long unseen; see :func:`unseen_runs`).
    """
    t0 = time.perf_counter()
    if settings.sigma_reach_m <= 0:
        reach = None
    prob = _Problem(uv, weight, f, cx, cy, fps, groups0, span0, settings, refine_focal, reach)
    if prob.reach_f.size:
        points0 = _bent(points0, prob)
    x0 = prob.pack(points0, groups0, rigid0)
    lb = np.full(prob.n_var, -np.inf)
    lb[2 : prob.nx : 3] = 0.05  # in front of the camera (z is the third parameter either way)
    lb[prob.i_groups : prob.i_focal] = 0.01
    x0 = np.maximum(x0, lb + 1e-9)
    if settings.jacobian == "analytic":
        jac_args: dict[str, object] = {"jac": prob.jacobian}
    elif settings.jacobian == "finite-difference":
        jac_args = {"jac": "2-point", "jac_sparsity": prob.pattern}
    else:
        raise ValueError(
            f"jacobian must be 'analytic' or 'finite-difference', got {settings.jacobian!r}"
        )
    single = threadpool_limits(1, "blas") if threadpool_limits else contextlib.nullcontext()
    with single:
        sol = _solve(prob, x0, lb, settings, jac_args)
    P, g, r, f_out = prob.unpack(sol.x)
    reproj = sol.fun[prob.r_reproj : prob.r_bones] / np.repeat(prob.obs_w, 2)
    rms = float(np.sqrt(np.mean(reproj**2))) if reproj.size else float("nan")
    initial = 0.5 * float(np.sum(prob.residuals(x0) ** 2))
    dt = time.perf_counter() - t0
    log.info(
        "refinement: %d frames, %d unknowns, %d residuals, %d evaluations, %.2f s, "
        "rms %.2f px, f %.1f px",
        prob.n,
        prob.n_var,
        prob.n_res,
        sol.nfev,
        dt,
        rms,
        f_out,
    )
    return RefineResult(P, g, r, f_out, float(sol.cost), initial, int(sol.nfev), dt, rms)


def _bent(points: np.ndarray, prob: _Problem) -> np.ndarray:
    """``points`` with each reach-held arm started bent: the hand moved along its line of
    sight to the assumed reach from the shoulder (the root nearer the camera), the elbow
    below the shoulder-hand line where both bones fit. An unseen elbow starts nearly on
    that line, where no step of the solver can bend it: the bones' residuals do not change,
    to first order, as the elbow moves off a straight arm."""
    out = points.copy()
    f, arm = prob.reach_f, prob.reach_arm
    arms = np.array(_ARMS)
    S, H = out[f, arms[arm, 0]], out[f, arms[arm, 2]]
    upper, fore = prob.reach_upper, prob.reach_fore
    ray = H / np.linalg.norm(H, axis=-1, keepdims=True)
    rs = np.sum(ray * S, axis=-1)
    disc = rs**2 - np.sum(S * S, axis=-1) + prob.reach_d**2
    H = ray * (rs - np.sqrt(np.maximum(disc, 0.0)))[:, None]
    d = H - S
    dist = np.maximum(np.linalg.norm(d, axis=-1), 1e-6)
    axis = d / dist[:, None]
    along = np.clip((upper**2 - fore**2 + dist**2) / (2 * dist), -upper, upper)
    down = np.array([0.0, 1.0, 0.0]) - axis[:, 1:2] * axis  # the camera's down, off the line
    down /= np.maximum(np.linalg.norm(down, axis=-1, keepdims=True), 1e-9)
    E = S + axis * along[:, None] + down * np.sqrt(upper**2 - along**2)[:, None]
    out[f, arms[arm, 1]], out[f, arms[arm, 2]] = E, H
    return out


def _loss(prob: _Problem, settings: RefineSettings) -> object:
    """The robust loss on the reprojections only (they come first); plain squares for the
    bones, smoothness, limits and priors, which must not be discounted when far off."""
    if settings.loss == "linear":
        return "linear"
    return data_only_loss(2 * prob.obs_f.size, settings.f_scale, settings.loss)


def _solve(
    prob: _Problem,
    x0: np.ndarray,
    lb: np.ndarray,
    settings: RefineSettings,
    jac_args: dict[str, object],
):  # type: ignore[no-untyped-def]
    return least_squares(
        prob.residuals,
        x0,
        bounds=(lb, np.inf),
        method="trf",
        tr_solver="lsmr",
        loss=_loss(prob, settings),
        x_scale="jac",
        max_nfev=settings.max_nfev,
        verbose=0,
        tr_options={
            "maxiter": settings.lsmr_maxiter,
            "atol": settings.lsmr_tol,
            "btol": settings.lsmr_tol,
        },
        **jac_args,  # type: ignore[arg-type]
    )


def unseen_runs(observed: np.ndarray, min_frames: int) -> np.ndarray:
    """(F, 2) bool: frames where the right and the left elbow (``observed`` (F, 16)) lie in a
    run of at least ``min_frames`` unobserved frames (a clip-long one included)."""
    out = np.zeros((observed.shape[0], 2), dtype=bool)
    for a, (_, elbow, _) in enumerate(_ARMS):
        gone = np.concatenate([[0], (~observed[:, elbow]).astype(np.int8), [0]])
        edges = np.diff(gone)
        for s, e in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
            if e - s >= min_frames:
                out[s:e, a] = True
    return out
