"""Metrics of a run, from recorded arrays only (no ROS, no simulation state).

The same functions serve ``pusupu simulate`` (arrays from the in-process
engine), ``pusupu run`` and offline analysis (arrays read back from a bag), so a
number in a summary means the same thing whichever way it was produced.
"""

from __future__ import annotations

import numpy as np

from pusupu_common.validation import InputError, finite_array

M_TO_MM = 1000.0


def position_error_mm(error_m: np.ndarray) -> dict:
    """Range and RMS of position errors per axis.

    Args:
        error_m: (n_samples, n_axes) following error, reference minus encoder
            reading (the PMAC convention, ``RunRecord.position_error_m``) [m]; a
            slider lagging a rising reference gives a positive error.
    Returns:
        ``{"min": [...], "max": [...], "rms": [...]}`` per axis [mm].
    """
    err = finite_array("position error [m]", error_m, (None, None)) * M_TO_MM
    if err.shape[0] == 0:
        raise InputError("position error samples", 0, "at least one sample")
    return {
        "min": err.min(axis=0).tolist(),
        "max": err.max(axis=0).tolist(),
        "rms": np.sqrt(np.mean(err ** 2, axis=0)).tolist(),
    }


def mean_abs_force_error_N(force_N: np.ndarray, force_ref_N: np.ndarray) -> list[float]:
    """Wen eq. 31's E per branch: the mean of |F_i - F_ref,i| over samples [N]."""
    force = finite_array("branch force [N]", force_N, (None, None))
    ref = finite_array("branch force reference [N]", force_ref_N, (None, None))
    if force.shape != ref.shape:
        raise InputError("branch force reference shape", ref.shape, f"the force shape {force.shape}")
    return np.mean(np.abs(force - ref), axis=0).tolist()


def improvement(e_new_N, e_base_N) -> list[float]:
    """Wen eq. 31: I_imp = |E_new - E_base| / |E_base| per branch (a fraction, not %).

    Note the absolute value in the numerator: as published, I_imp is positive
    whether the new controller is better or worse. ``signed_improvement``
    keeps the sign, so a report can say which way it went.
    """
    new = np.asarray(e_new_N, dtype=float)
    base = np.asarray(e_base_N, dtype=float)
    if np.any(base == 0):
        raise InputError("E_base [N]", base.tolist(), "non-zero mean absolute errors")
    return (np.abs(new - base) / np.abs(base)).tolist()


def signed_improvement(e_new_N, e_base_N) -> list[float]:
    """(E_base - E_new) / E_base per branch: > 0 where the new controller is better."""
    new = np.asarray(e_new_N, dtype=float)
    base = np.asarray(e_base_N, dtype=float)
    if np.any(base == 0):
        raise InputError("E_base [N]", base.tolist(), "non-zero mean absolute errors")
    return ((base - new) / np.abs(base)).tolist()


def peak_abs(values: np.ndarray) -> list[float]:
    """Largest |value| per column over samples."""
    arr = finite_array("values", values, (None, None))
    return np.max(np.abs(arr), axis=0).tolist()


def settling_time_s(t_s: np.ndarray, error: np.ndarray, t_event_s: float, band: float) -> float:
    """Time after ``t_event_s`` until |error| stays inside ``band`` for good.

    Returns 0 when the error never leaves the band after the event, and
    ``inf`` when it is outside the band at the last sample.
    """
    t = np.asarray(t_s, dtype=float)
    e = np.abs(np.asarray(error, dtype=float))
    after = t >= t_event_s
    outside = np.nonzero(after & (e > band))[0]
    if outside.size == 0:
        return 0.0
    last = outside[-1]
    if last == len(t) - 1:
        return float("inf")
    return float(t[last + 1] - t_event_s)


# -- statistics over noise seeds (pusupu compare --seeds) --
CONFIDENCE = 0.95      # confidence level of the intervals
SIGNIFICANCE = 0.05    # level of the paired test: p < SIGNIFICANCE is "significant at 5 %"


def mean_confidence_interval(samples, confidence: float = CONFIDENCE) -> dict:
    """Mean and Student-t confidence interval of the mean of ``samples`` (one value per seed).

    mean +- t_{(1 + confidence) / 2, n - 1} * s / sqrt(n), s the sample standard deviation
    (ddof 1): the interval for independent draws of a normal quantity whose spread is
    estimated from the n draws themselves. With n = 1 there is no spread to estimate:
    ``low``/``high`` are None.
    """
    # pusupu analyze loads no scipy (test_analyze's import profile); the statistics of compare and sensitivity do
    from scipy.stats import t as student_t  # lazy: scipy.stats, 0.83 s (median of 3, timed after the analysis)

    x = finite_array("samples", samples, (None,))
    n = int(x.size)
    if n == 0:
        raise InputError("samples", 0, "at least one value")
    mean = float(np.mean(x))
    if n == 1:
        return {"n": 1, "mean": mean, "std": None, "half_width": None, "low": None, "high": None,
                "confidence": confidence}
    std = float(np.std(x, ddof=1))
    half = float(student_t.ppf(0.5 + confidence / 2.0, n - 1)) * std / np.sqrt(n)
    return {"n": n, "mean": mean, "std": std, "half_width": half, "low": mean - half, "high": mean + half,
            "confidence": confidence}


def paired_test(base, new, alpha: float = SIGNIFICANCE) -> dict:
    """Two-sided paired t-test of ``new`` against ``base`` (one pair per seed, both runs of a
    pair on the same noise sequence): H0 "mean of new - base is 0" (``scipy.stats.ttest_rel``).

    Returns ``mean_difference`` (new - base), ``t``, ``p_value``, ``significant``
    (p < ``alpha``) and ``n``. With n < 2 there is no test (``p_value`` None). When the
    differences do not vary between seeds, t is infinite (``t`` None, p = 0) for a non-zero
    difference and there is nothing to test (p = 1) for a zero one; ``scipy`` would return nan.
    """
    from scipy.stats import ttest_rel  # lazy: scipy.stats, 0.83 s (see mean_confidence_interval)

    b = finite_array("base samples", base, (None,))
    m = finite_array("new samples", new, (b.size,))
    d = m - b
    n = int(d.size)
    out = {"test": "paired t-test, two-sided", "n": n, "mean_difference": float(np.mean(d)) if n else None,
           "alpha": alpha}
    if n < 2:
        return dict(out, t=None, p_value=None, significant=False)
    if np.all(d == d[0]):       # t = mean / 0: no finite t (None), the limit's p
        if d[0] == 0:
            return dict(out, t=None, p_value=1.0, significant=False)
        return dict(out, t=None, p_value=0.0, significant=True)
    res = ttest_rel(m, b)
    p = float(res.pvalue)
    return dict(out, t=float(res.statistic), p_value=p, significant=bool(p < alpha))


def envelope(t: np.ndarray, y: np.ndarray, max_points: int) -> tuple[np.ndarray, np.ndarray]:
    """At most ``max_points`` samples of (t, y): per bucket of consecutive samples its
    minimum and maximum, in time order, so peaks survive the reduction."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    n = len(t)
    if n <= max_points:
        return t, y
    buckets = max(1, max_points // 2)
    edges = np.linspace(0, n, buckets + 1).astype(int)
    idx = []
    for a, b in zip(edges[:-1], edges[1:]):
        if b <= a:
            continue
        seg = y[a:b]
        i, j = a + int(np.nanargmin(seg)), a + int(np.nanargmax(seg))
        idx.extend(sorted({i, j}))
    idx = np.asarray(idx)
    return t[idx], y[idx]
