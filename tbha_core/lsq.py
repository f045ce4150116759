"""A robust loss for the data only, and whitened variables, for ``scipy.optimize.least_squares``.

``least_squares``' built-in losses apply to every residual, so a prior or a constraint that is
far from satisfied (exactly when it matters) would be discounted like an outlier. Its
``loss`` may be a callable on the squared residuals; this one is robust on the first
``n_robust`` residuals (the measurements) and plain squares on the rest (priors and
constraints).

A clip's fit has a few unknowns every residual reads and many per frame, coupled only to
nearby frames; :func:`whitened_least_squares` runs ``least_squares`` in variables where the
start's curvature is the identity, so that its inner LSMR solves take a fifth of the products
with the Jacobian.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import scipy.linalg
import scipy.optimize
import scipy.sparse as sp
from scipy.sparse.linalg import LinearOperator


def data_only_loss(
    n_robust: int, scale: float, kind: str = "soft_l1"
) -> Callable[[np.ndarray], np.ndarray]:
    """A ``loss`` callable for ``least_squares(..., f_scale=1)``.

    kind: ``"soft_l1"`` (rho = 2 c² (sqrt(1 + z / c²) - 1)) or ``"huber"`` (quadratic up to c,
    then linear), with c = ``scale`` in the residuals' units, on residuals ``[:n_robust]``.
    """
    if kind not in ("soft_l1", "huber"):
        raise ValueError(f"kind must be 'soft_l1' or 'huber', got {kind!r}")
    c2 = float(scale) ** 2

    def loss(z: np.ndarray) -> np.ndarray:
        rho = np.empty((3, z.size))
        rho[0], rho[1], rho[2] = z, 1.0, 0.0
        zr = z[:n_robust]
        if kind == "soft_l1":
            t = 1.0 + zr / c2
            rho[0, :n_robust] = 2.0 * c2 * (np.sqrt(t) - 1.0)
            rho[1, :n_robust] = t**-0.5
            rho[2, :n_robust] = -0.5 / c2 * t**-1.5
        else:
            big = zr > c2
            sq = np.sqrt(np.where(big, zr, c2))
            rho[0, :n_robust] = np.where(big, 2.0 * np.sqrt(c2) * sq - c2, zr)
            rho[1, :n_robust] = np.where(big, np.sqrt(c2) / sq, 1.0)
            rho[2, :n_robust] = np.where(big, -0.5 * np.sqrt(c2) / sq**3, 0.0)
        return rho

    return loss


#: Added to the diagonal of JᵀJ before it is factored, relative to its mean (a parameter that
#: no residual reads would otherwise make the factor singular).
_RIDGE = 1e-9


class Whitening:
    """The change of variables x = x0 + M y that makes J0ᵀJ0 the identity in y, where the
    unknowns are ``n_global`` leading ones read by every residual (a model's dimensions) and
    the rest per-frame ones coupled only to nearby frames (a pose and its smoothness priors).

    M = blockdiag(Ug⁻¹, Uf⁻¹), from the Cholesky factors of J0ᵀJ0's two diagonal blocks (their
    coupling is left out): the global block is small and dense, the frames' block banded
    (``scipy.linalg.cholesky_banded``, solves by LAPACK's ``tbtrs``). Raises
    ``numpy.linalg.LinAlgError`` where a block is not positive definite.
    """

    def __init__(self, J0: sp.spmatrix, n_global: int) -> None:
        J0 = sp.csc_matrix(J0)
        Jg, Jf = J0[:, :n_global], J0[:, n_global:]
        Hg = (Jg.T @ Jg).toarray()
        Hg += np.eye(n_global) * (_RIDGE * np.trace(Hg) / max(n_global, 1) + 1e-12)
        self._Ug = scipy.linalg.cholesky(Hg, lower=False)
        H = (Jf.T @ Jf).tocoo()
        upper = H.col >= H.row
        kd = int(np.max(H.col[upper] - H.row[upper], initial=0))
        ab = np.zeros((kd + 1, H.shape[0]))  # LAPACK's upper banded storage
        ab[kd + H.row[upper] - H.col[upper], H.col[upper]] = H.data[upper]
        ab[kd] += _RIDGE * float(np.mean(H.diagonal())) + 1e-12
        self._Uf = scipy.linalg.cholesky_banded(ab, lower=False)
        self.n_global = n_global
        self.bandwidth = kd

    def _solve(self, v: np.ndarray, trans: str) -> np.ndarray:
        g = self.n_global
        out = np.empty_like(v)
        out[:g] = scipy.linalg.solve_triangular(self._Ug, v[:g], lower=False, trans=trans)
        x, info = scipy.linalg.lapack.dtbtrs(self._Uf, v[g:, None], uplo="U", trans=trans)
        if info != 0:
            raise np.linalg.LinAlgError(f"tbtrs failed (info {info})")
        out[g:] = x[:, 0]
        return out

    def apply(self, y: np.ndarray) -> np.ndarray:
        """M y."""
        return self._solve(np.asarray(y, dtype=float).ravel(), "N")

    def apply_t(self, z: np.ndarray) -> np.ndarray:
        """Mᵀ z."""
        return self._solve(np.asarray(z, dtype=float).ravel(), "T")


def whitened_least_squares(
    fun: Callable[[np.ndarray], np.ndarray],
    jac: Callable[[np.ndarray], sp.spmatrix],
    x0: np.ndarray,
    n_global: int,
    **kwargs: object,
) -> scipy.optimize.OptimizeResult:
    """``least_squares(fun, x0, jac=jac, method="trf", **kwargs)`` over :class:`Whitening`'s
    variables, its LSMR steps on J M; the result's ``x`` is mapped back (``fun`` and ``cost``
    are the same in both).

    ``least_squares``' own ``x_scale="jac"`` scales each unknown by its column's norm, which
    leaves the inner LSMR solve with a pose's rotation and translation pulling against each
    other and the frames chained by the smoothness priors: on a minute's whole torso fit, a
    median of 56 LSMR iterations a step (each a product with J and one with Jᵀ); whitened,
    11, and the trust region has J0's shape. Without a positive definite JᵀJ the fit runs
    unwhitened, with ``x_scale="jac"``.
    """
    x0 = np.asarray(x0, dtype=float)
    J0 = jac(x0)
    try:
        M = Whitening(J0, n_global)
    except np.linalg.LinAlgError:
        return scipy.optimize.least_squares(
            fun,
            x0,
            jac=jac,
            method="trf",
            x_scale="jac",
            **kwargs,  # type: ignore[arg-type]
        )

    def jac_y(y: np.ndarray) -> LinearOperator:
        J = sp.csr_matrix(J0 if not np.any(y) else jac(x0 + M.apply(y)))  # the start's, once
        JT = J.T.tocsr()
        return LinearOperator(
            J.shape,
            matvec=lambda v: J @ M.apply(v),
            rmatvec=lambda r: M.apply_t(JT @ np.ravel(r)),
            dtype=float,
        )

    sol = scipy.optimize.least_squares(
        lambda y: fun(x0 + M.apply(y)),
        np.zeros_like(x0),
        jac=jac_y,
        method="trf",
        tr_solver="lsmr",
        x_scale=1.0,
        **kwargs,  # type: ignore[arg-type]
    )
    sol.x = x0 + M.apply(sol.x)
    return sol
