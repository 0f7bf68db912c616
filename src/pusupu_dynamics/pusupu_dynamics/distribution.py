"""Force distribution G tau = F' for the redundantly actuated 6PUS-UPU (Dou eqs. 44-49; docs/design.md §5).

The result type :class:`Distribution` is the production one (``inverse_dynamics`` fills
it from the compiled kernels in ``fast``). The distributors below are the vectorised
numpy REFERENCE of those kernels, which the tests compare them against (and which also
take any WLS weights); production code does not call them. Interchangeable distributors with one call and one result type (CASPR style):

    dist = Minimax(force_limits_N=None)          # or WeightedLeastSquares(), NonRedundant()
    res = dist.distribute(G, F_prime)            # G (..., 6, 7), F' (..., 6)
    res.tau, res.branch_force_N, res.constraint_torque_Nm, res.method, res.condition_number, res.residual

tau = (F_q1 .. F_q6 [N], M_c [Nm]). A G whose condition number exceeds
``condition_number_max`` (shipped ``config/distribution_default.yaml``) is refused with
an InputError naming the sample and the value.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pusupu_common.validation import InputError, finite_array, positive

# re-exported: the shared checks, defaults and branch numbering live in checks
from .checks import (BRANCHES, CONSTRAINT_TORQUE, NON_REDUNDANT_COLUMNS, REDUNDANT_BRANCH, check_force_limits, defaults,  # noqa: F401
                     refuse_infeasible_limits, refuse_near_singular)


@dataclass(frozen=True)
class Distribution:
    """Result of one distribution over a batch of samples.

    tau (..., 7): (F_q1 .. F_q6 [N], M_c [Nm]); branch_force_N (..., 6); constraint_torque_Nm (...);
    method: "wls" | "non_redundant" | "minimax"; condition_number (...) of the G used;
    residual (...): max |G tau - F'| over the six components [N or Nm].
    """

    tau: np.ndarray
    branch_force_N: np.ndarray
    constraint_torque_Nm: np.ndarray
    method: str
    condition_number: np.ndarray
    residual: np.ndarray

    @classmethod
    def of(cls, tau: np.ndarray, method: str, condition_number: np.ndarray, residual: np.ndarray) -> "Distribution":
        """The result for tau (..., 7) = (F_q1 .. F_q6, M_c)."""
        return cls(tau=tau, branch_force_N=tau[..., :BRANCHES], constraint_torque_Nm=tau[..., CONSTRAINT_TORQUE],
                   method=method, condition_number=condition_number, residual=residual)


def _check_inputs(G, F_prime):
    G = finite_array("G (force matrix)", G, (6, 7))
    F = finite_array("F' (generalized force)", F_prime, (6,))
    if G.shape[:-2] != F.shape[:-1]:
        raise InputError("F' (generalized force) shape", F.shape,
                         f"sample dimensions matching G {G.shape} -> {G.shape[:-2] + (6,)}")
    return G, F


def condition_numbers(G: np.ndarray) -> np.ndarray:
    """2-norm condition number sigma_max / sigma_min of each matrix in G (..., 6, n)."""
    # sigma^2 are the eigenvalues of the symmetric 6x6 G G^T (3x cheaper than a batched SVD;
    # relative accuracy of sigma_min ~ eps * cond^2, ample for cond up to ~1e6).
    lam = np.linalg.eigvalsh(G @ np.swapaxes(G, -1, -2))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(lam[..., 0] > 0.0, np.sqrt(lam[..., -1] / lam[..., 0]), np.inf)


def _result(G, F, tau, method, cond):
    resid = np.max(np.abs(np.einsum("...ij,...j->...i", G, tau) - F), axis=-1)
    return Distribution.of(tau, method, cond, resid)


class Distributor:
    """Common interface: ``distribute(G, F_prime) -> Distribution``."""

    method = "base"

    def __init__(self, condition_number_max: float | None = None):
        self.condition_number_max = positive(
            "condition_number_max",
            defaults()["condition_number_max"] if condition_number_max is None else condition_number_max)

    #: True when the distributor uses the full 6x7 G (its condition number can be shared).
    uses_full_G = True

    def distribute(self, G, F_prime) -> Distribution:
        G, F = _check_inputs(G, F_prime)
        return self._distribute(G, F)

    def _distribute(self, G, F, cond=None) -> Distribution:  # pragma: no cover - abstract
        raise NotImplementedError


def _wls_tau(G, F, w_inv):
    GW = G * w_inv                                               # G W^-1
    A = GW @ np.swapaxes(G, -1, -2)                              # G W^-1 G^T
    lam = np.linalg.solve(A, F[..., None])[..., 0]
    return np.einsum("...ji,...j->...i", GW, lam)                # W^-1 G^T lam


class WeightedLeastSquares(Distributor):
    """tau = W^-1 G^T (G W^-1 G^T)^-1 F' (Dou eq. 49 with weights), minimising tau^T W tau.

    ``weights``: 7 positive diagonal entries of W (6 branches, then M_c); default W = I (Dou).
    """

    method = "wls"

    def __init__(self, weights=None, condition_number_max: float | None = None):
        super().__init__(condition_number_max)
        if weights is None:
            self.w_inv = np.ones(7)
        else:
            w = finite_array("weights (diagonal of W)", weights, (7,))
            if w.ndim != 1 or np.any(w <= 0.0):
                raise InputError("weights (diagonal of W)", w, "7 positive numbers (6 branches, then M_c)")
            self.w_inv = 1.0 / w

    def _distribute(self, G, F, cond=None):
        cond = condition_numbers(G) if cond is None else cond
        refuse_near_singular(cond, self.condition_number_max, "G (6x7)")
        return _result(G, F, _wls_tau(G, F, self.w_inv), self.method, cond)


class NonRedundant(Distributor):
    """The non-redundant reference: branch 6 removed (F_q6 = 0), G reduced to 6 x 6."""

    method = "non_redundant"
    uses_full_G = False

    def _distribute(self, G, F, cond=None):
        Gr = G[..., :, NON_REDUNDANT_COLUMNS]
        cond = condition_numbers(Gr)
        refuse_near_singular(cond, self.condition_number_max, "G without branch 6 (6x6)")
        x = np.linalg.solve(Gr, F[..., None])[..., 0]
        tau = np.zeros(F.shape[:-1] + (7,))
        tau[..., NON_REDUNDANT_COLUMNS] = x
        return _result(G, F, tau, self.method, cond)


def null_vector(G: np.ndarray) -> np.ndarray:
    """Unit vector spanning the (1-D) null space of each full-rank G (..., 6, 7)."""
    # Projector onto the null space: P = I - G^T (G G^T)^-1 G; its largest column spans it.
    X = np.linalg.solve(G @ np.swapaxes(G, -1, -2), G)
    P = np.eye(7) - np.swapaxes(G, -1, -2) @ X
    k = np.argmax(np.diagonal(P, axis1=-2, axis2=-1), axis=-1)
    n = np.take_along_axis(P, k[..., None, None], axis=-1)[..., 0]
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def minimax_parameter(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """t minimising f(t) = max_i |a_i + t b_i| exactly, vectorized; a, b (..., m).

    f is convex and piecewise linear; its minimum lies at a breakpoint: where two pieces
    a_i + t b_i = +-(a_k + t b_k) cross, or where one piece is zero. We evaluate f at every
    such candidate (m(m-1) + m of them) and keep the best, so the result is exact up to
    rounding (no iteration, no tolerance).
    """
    m = a.shape[-1]
    iu, ku = np.triu_indices(m, 1)
    ai, bi, ak, bk = a[..., iu], b[..., iu], a[..., ku], b[..., ku]
    with np.errstate(divide="ignore", invalid="ignore"):
        c1 = (ak - ai) / (bi - bk)            # a_i + t b_i = a_k + t b_k
        c2 = -(ak + ai) / (bi + bk)           # a_i + t b_i = -(a_k + t b_k)
        c3 = -a / b                           # a_i + t b_i = 0
    cand = np.concatenate([c1, c2, c3, np.zeros(a.shape[:-1] + (1,))], axis=-1)
    cand = np.where(np.isfinite(cand), cand, 0.0)
    f = np.max(np.abs(a[..., None, :] + cand[..., :, None] * b[..., None, :]), axis=-1)
    best = np.argmin(f, axis=-1)
    return np.take_along_axis(cand, best[..., None], axis=-1)[..., 0]


class Minimax(Distributor):
    """Exact minimax: minimise max_i |F_qi| over all tau with G tau = F' (docs/design.md §5.4).

    The solutions are tau = tau_0 + t n with n spanning the 1-D null space of G, so this
    is a one-variable convex piecewise-linear problem, solved exactly by
    :func:`minimax_parameter`. With ``force_limits_N`` (6 positive values) every branch
    must also satisfy |F_qi| <= limit_i: that restricts t to an interval, and the
    minimiser of the convex f over it is the unconstrained one clipped to it. An empty
    interval (no admissible distribution) is an InputError naming the sample.
    """

    method = "minimax"

    def __init__(self, force_limits_N=None, condition_number_max: float | None = None):
        super().__init__(condition_number_max)
        self.limits = check_force_limits(force_limits_N)

    def _distribute(self, G, F, cond=None):
        cond = condition_numbers(G) if cond is None else cond
        refuse_near_singular(cond, self.condition_number_max, "G (6x7)")
        tau0 = _wls_tau(G, F, np.ones(7))
        n = null_vector(G)
        a, b = tau0[..., :BRANCHES], n[..., :BRANCHES]
        t = minimax_parameter(a, b)
        if self.limits is not None:
            lim = self.limits
            with np.errstate(divide="ignore", invalid="ignore"):
                t1, t2 = (-lim - a) / b, (lim - a) / b
            small = np.abs(b) < 1e-12
            lo = np.where(small, -np.inf, np.minimum(t1, t2)).max(axis=-1)
            hi = np.where(small, np.inf, np.maximum(t1, t2)).min(axis=-1)
            fixed_bad = np.any(small & (np.abs(a) > lim), axis=-1)
            refuse_infeasible_limits(lim, (lo > hi) | fixed_bad, np.max(np.abs(a + t[..., None] * b), axis=-1))
            t = np.clip(t, lo, hi)
        tau = tau0 + t[..., None] * n
        return _result(G, F, tau, self.method, cond)


METHODS = {"non_redundant": NonRedundant, "wls": WeightedLeastSquares, "minimax": Minimax}
