"""The whitened least-squares fit (tbha_core.lsq)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.optimize import least_squares

from tbha_core.lsq import Whitening, whitened_least_squares

N_GLOBAL, N_FRAMES, PER_FRAME = 3, 40, 4


def _chain_problem(seed: int = 0):  # type: ignore[no-untyped-def]
    """A clip-shaped problem: a few unknowns every residual reads (a scale and an offset of
    the model), per-frame unknowns each seen through them, and smoothness priors that tie
    each frame to the next two; nonlinear through the global scale."""
    rng = np.random.default_rng(seed)
    truth_g = np.array([1.4, -0.3, 0.2])
    truth_f = np.cumsum(rng.normal(0, 0.1, (N_FRAMES, PER_FRAME)), axis=0)
    A = rng.normal(0, 1, (N_FRAMES, 6, PER_FRAME))  # each frame's measurement model
    obs = np.einsum("fij,fj->fi", A, truth_f) * truth_g[0] + truth_g[1] + truth_g[2] * np.arange(6)
    obs += rng.normal(0, 0.01, obs.shape)
    smooth = 3.0

    def split(x):  # type: ignore[no-untyped-def]
        return x[:N_GLOBAL], x[N_GLOBAL:].reshape(N_FRAMES, PER_FRAME)

    def fun(x):  # type: ignore[no-untyped-def]
        g, f = split(x)
        pred = np.einsum("fij,fj->fi", A, f) * g[0] + g[1] + g[2] * np.arange(6)
        accel = smooth * (f[2:] - 2 * f[1:-1] + f[:-2])
        return np.concatenate([(pred - obs).ravel(), accel.ravel(), [10.0 * (x[0] - 1.4)]])

    def jac(x):  # type: ignore[no-untyped-def]
        g, f = split(x)
        n_obs = N_FRAMES * 6
        J = sp.lil_matrix((n_obs + (N_FRAMES - 2) * PER_FRAME + 1, x.size))
        af = np.einsum("fij,fj->fi", A, f)
        for fr in range(N_FRAMES):
            r = slice(fr * 6, fr * 6 + 6)
            J[r, 0] = af[fr][:, None]
            J[r, 1] = np.ones((6, 1))
            J[r, 2] = np.arange(6)[:, None]
            c = N_GLOBAL + fr * PER_FRAME
            J[r, c : c + PER_FRAME] = A[fr] * g[0]
        for fr in range(N_FRAMES - 2):
            for k in range(PER_FRAME):
                row = n_obs + fr * PER_FRAME + k
                for d, w in ((0, 1.0), (1, -2.0), (2, 1.0)):
                    J[row, N_GLOBAL + (fr + d) * PER_FRAME + k] = smooth * w
        J[J.shape[0] - 1, 0] = 10.0
        return J.tocsr()

    x0 = np.concatenate([[1.0, 0.0, 0.0], np.zeros(N_FRAMES * PER_FRAME)])
    return fun, jac, x0


def test_whitening_makes_the_starts_curvature_the_identity_on_each_block() -> None:
    fun, jac, x0 = _chain_problem()
    J0 = jac(x0 + 0.1)
    M = Whitening(J0, N_GLOBAL)
    assert M.bandwidth == 2 * PER_FRAME  # a frame's unknowns reach two frames on
    eye = np.eye(x0.size)
    JM = J0 @ np.column_stack([M.apply(e) for e in eye])
    H = JM.T @ JM
    g = slice(0, N_GLOBAL)
    f = slice(N_GLOBAL, None)
    np.testing.assert_allclose(H[g, g], np.eye(N_GLOBAL), atol=1e-6)
    np.testing.assert_allclose(H[f, f], np.eye(x0.size - N_GLOBAL), atol=1e-6)
    # Mᵀ is M's transpose
    MT = np.column_stack([M.apply_t(e) for e in eye])
    M_full = np.column_stack([M.apply(e) for e in eye])
    np.testing.assert_allclose(MT, M_full.T, atol=1e-9)


def test_the_whitened_fit_ends_where_a_dense_exact_solve_does() -> None:
    fun, jac, x0 = _chain_problem()
    exact = least_squares(fun, x0, jac=lambda x: jac(x).toarray(), method="trf", xtol=1e-12)
    got = whitened_least_squares(fun, jac, x0, N_GLOBAL, xtol=1e-12, ftol=1e-12, gtol=1e-12)
    assert got.cost == pytest.approx(exact.cost, rel=1e-6)
    np.testing.assert_allclose(got.x, exact.x, atol=1e-5)
    np.testing.assert_allclose(got.fun, fun(got.x))  # x is back in the caller's variables
