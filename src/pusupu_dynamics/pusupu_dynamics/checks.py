"""Input checks and the refusal messages of the mechanism model (no numba, no geometry).

Shared by the production kernels' wrappers (``fast``, ``inverse_dynamics``) and the
numpy reference (``kinematics``, ``kane``, ``distribution``), so that both refuse the
same input with the same message while each quantity is computed in one place.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from pusupu_common.config import check_keys, shipped_yaml
from pusupu_common.contract import BRANCHES, REDUNDANT_BRANCH  # noqa: F401 - re-exported for the models
from pusupu_common.validation import InputError, finite_array, positive

# Branch numbering (Dou Fig. 6; the graph contract's): branches 1-6 are indices 0-5 of
# tau = (F_q1 .. F_q6, M_c); branch 6 is the force-controlled, redundant one; M_c is tau's
# last entry.
CONSTRAINT_TORQUE = BRANCHES
NON_REDUNDANT_COLUMNS = tuple(i for i in range(BRANCHES + 1) if i != REDUNDANT_BRANCH)   # G without branch 6
# the planner's force distributions (pusupu_dynamics.planner); here so that reading a run's
# scenario back needs no geometry
PLANNER_METHODS = ("wls", "minimax", "non_redundant")


@lru_cache(maxsize=1)
def defaults() -> dict:
    """The shipped distribution defaults (``config/distribution_default.yaml``, read once)."""
    data = shipped_yaml("pusupu_dynamics", "distribution_default.yaml")
    check_keys(data, {"condition_number_max"}, where="distribution_default.yaml")
    positive("condition_number_max", data["condition_number_max"], where="distribution_default.yaml")
    return data


def check_q(q, name: str = "q") -> np.ndarray:
    """q as a float array of shape (..., 6), finite; InputError otherwise."""
    return finite_array(name + " (x, y, z [m], alpha, beta, gamma [rad])", q, (6,))


def check_state(q, qd, qdd=None):
    """(q, qd, qdd) as finite float arrays of one shape (..., 6); qdd may be None."""
    q = check_q(q)
    qd = finite_array("qd (velocity of q)", qd, (6,))
    if qd.shape != q.shape:
        raise InputError("qd (velocity of q) shape", qd.shape, f"the shape of q, {q.shape}")
    if qdd is not None:
        qdd = finite_array("qdd (acceleration of q)", qdd, (6,))
        if qdd.shape != q.shape:
            raise InputError("qdd (acceleration of q) shape", qdd.shape, f"the shape of q, {q.shape}")
    return q, qd, qdd


def check_wrench(wrench) -> np.ndarray:
    return finite_array("external_wrench (Fx, Fy, Fz [N], Mx, My, Mz [Nm])", wrench, (6,))


def sample_label(shape: tuple[int, ...], flat_index: int) -> str:
    if not shape:
        return "the pose"
    return f"sample {tuple(int(i) for i in np.unravel_index(flat_index, shape))}" if len(shape) > 1 \
        else f"sample {flat_index}"


def refuse_pose(geom, q: np.ndarray, slider_m: np.ndarray, reach_m2: np.ndarray) -> None:
    """InputError for the first sample whose link cannot reach its rail or whose slider
    leaves the stroke. q (..., 6); slider_m, reach_m2 = L^2 - h_i^2 (..., 6)."""
    shape = q.shape[:-1]
    flat_q = q.reshape(-1, 6)
    L = geom.link_length_m
    if not np.all(reach_m2 > 0.0):
        flat = int(np.argmax(~(reach_m2 > 0.0).reshape(-1)))
        s_idx, branch = divmod(flat, 6)
        horiz = float(np.sqrt(max(L * L - reach_m2.reshape(-1)[flat], 0.0)))
        raise InputError(
            f"horizontal distance from rail {branch + 1} to platform joint {branch + 1} [m]", horiz,
            f"less than the link length {L} m (the link cannot reach its rail at "
            f"{sample_label(shape, s_idx)}, q = {np.array2string(flat_q[s_idx], precision=4)})")
    low, high = geom.slider_min_m, geom.slider_max_m
    bad = (slider_m < low) | (slider_m > high)
    if np.any(bad):
        flat = int(np.argmax(bad.reshape(-1)))
        s_idx, branch = divmod(flat, 6)
        raise InputError(
            f"slider {branch + 1} height [m]", float(slider_m.reshape(-1)[flat]),
            f"the stroke [{low}, {high}] m (at {sample_label(shape, s_idx)}, "
            f"q = {np.array2string(flat_q[s_idx], precision=4)})")


def refuse_near_singular(cond: np.ndarray, limit: float, what: str) -> None:
    """InputError naming the first sample whose condition number exceeds ``limit``."""
    bad = ~(cond <= limit)
    if np.any(bad):
        flat = int(np.argmax(bad.reshape(-1)))
        idx = np.unravel_index(flat, cond.shape) if cond.shape else ()
        raise InputError(f"condition number of {what}", f"{float(cond.reshape(-1)[flat]):.4g} at sample "
                         f"{tuple(int(i) for i in idx)}",
                         f"at most condition_number_max = {limit:g} (near-singular pose refused)")


def refuse_infeasible_limits(limits: np.ndarray, infeasible: np.ndarray, best_N: np.ndarray) -> None:
    """InputError naming the first sample where the minimax force limits admit no distribution."""
    if np.any(infeasible):
        flat = int(np.argmax(infeasible.reshape(-1)))
        idx = tuple(int(i) for i in np.unravel_index(flat, infeasible.shape)) if infeasible.shape else ()
        raise InputError("force_limits_N", np.asarray(limits).tolist(),
                         f"limits that admit a distribution at sample {idx} (the smallest possible "
                         f"largest branch force there is {float(best_N.reshape(-1)[flat]):.1f} N)")


def check_force_limits(force_limits_N) -> np.ndarray | None:
    if force_limits_N is None:
        return None
    lim = finite_array("force_limits_N", force_limits_N, (6,))
    if lim.ndim != 1 or np.any(lim <= 0.0):
        raise InputError("force_limits_N", lim, "6 positive branch force limits [N]")
    return lim


G_WHAT = {True: "G (6x7)", False: "G without branch 6 (6x6)"}
