"""Small statistics over repeated runs (seeds): mean with a Student-t confidence
interval, and the paired t-test of two controllers run on the same seeds.

Repeated runs differ only in the load cell's noise seed, so the runs of two
controllers on seed s share the noise sequence: their difference is paired, and
the paired test (on d_s = x_new,s - x_base,s) removes the noise common to both.
"""

from __future__ import annotations

import math

import numpy as np

from pusupu_common.validation import InputError, finite_array, in_range

DEFAULT_CONFIDENCE = 0.95


def mean_ci(samples, confidence: float = DEFAULT_CONFIDENCE) -> dict:
    """Mean of ``samples`` and its two-sided ``confidence`` interval by Student's t.

    CI = mean -+ t_{(1+c)/2, n-1} * s / sqrt(n), s the sample standard deviation
    (ddof 1). Needs n >= 2. Returns ``{"n", "mean", "std", "ci_low", "ci_high",
    "half_width", "confidence"}``; with zero spread the interval is the mean itself.
    """
    from scipy.stats import t as student_t

    x = finite_array("samples", samples, (None,))
    n = int(x.size)
    if n < 2:
        raise InputError("number of samples", n, "at least 2 (a confidence interval needs a spread)")
    c = in_range("confidence", confidence, 0.0, 1.0, low_open=True, high_open=True)
    mean = float(np.mean(x))
    std = float(np.std(x, ddof=1))
    half = float(student_t.ppf(0.5 + c / 2.0, n - 1) * std / math.sqrt(n))
    return {"n": n, "mean": mean, "std": std, "ci_low": mean - half, "ci_high": mean + half,
            "half_width": half, "confidence": c}


def paired_difference(new, base, confidence: float = DEFAULT_CONFIDENCE) -> dict:
    """The paired difference new - base over matched samples (same seeds).

    Returns :func:`mean_ci` of d = new - base, plus ``t`` and two-sided ``p`` of the
    paired t-test (``scipy.stats.ttest_rel``; None when all d are equal, where the
    test is undefined) and ``significant``: the CI excludes 0 (equivalent to
    p < 1 - confidence when the spread is non-zero; with zero spread, d != 0).
    """
    from scipy.stats import ttest_rel

    a = finite_array("new samples", new, (None,))
    b = finite_array("base samples", base, (None,))
    if a.shape != b.shape:
        raise InputError("base samples", b.size, f"as many as the new samples ({a.size}), paired by seed")
    out = mean_ci(a - b, confidence)
    if out["std"] > 0.0:
        res = ttest_rel(a, b)
        out["t"], out["p"] = float(res.statistic), float(res.pvalue)
    else:
        out["t"], out["p"] = None, None
    out["significant"] = bool(out["ci_low"] > 0.0 or out["ci_high"] < 0.0)
    return out
