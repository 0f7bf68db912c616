"""Statistics over noise seeds (``pusupu compare --seeds``): confidence intervals, the paired
test and the verdict, against independent references and on constructed inputs."""

import math

import numpy as np
import pytest
from scipy import stats

from pusupu_analysis import metrics as analysis

from pusupu_experiments import compare
from pusupu_common.validation import InputError


@pytest.mark.parametrize("n", [2, 3, 5, 10, 30])
def test_confidence_interval_equals_scipys_t_interval(n):
    rng = np.random.default_rng(n)
    for _ in range(20):
        x = rng.normal(10.0, rng.uniform(0.01, 5.0), n)
        ci = analysis.mean_confidence_interval(x)
        low, high = stats.t.interval(0.95, n - 1, loc=np.mean(x), scale=stats.sem(x))
        assert ci["n"] == n and ci["mean"] == pytest.approx(np.mean(x), rel=1e-14)
        assert ci["low"] == pytest.approx(low, rel=1e-12) and ci["high"] == pytest.approx(high, rel=1e-12)
        assert ci["half_width"] == pytest.approx((high - low) / 2, rel=1e-12)


def test_confidence_interval_of_one_seed_has_no_width_and_empty_input_is_refused():
    ci = analysis.mean_confidence_interval([3.5])
    assert ci["mean"] == 3.5 and ci["low"] is None and ci["high"] is None
    with pytest.raises(InputError, match="samples"):
        analysis.mean_confidence_interval([])
    with pytest.raises(InputError, match="samples"):
        analysis.mean_confidence_interval([1.0, math.nan])


def _t_test_by_hand(base, new):
    """The paired t-test from its definition: t = mean(d) / (s_d / sqrt(n)), two-sided p."""
    d = np.asarray(new, float) - np.asarray(base, float)
    n = d.size
    t = d.mean() / (d.std(ddof=1) / math.sqrt(n))
    return t, 2.0 * stats.t.sf(abs(t), n - 1)


def test_paired_test_equals_the_definition():
    rng = np.random.default_rng(7)
    for n in (2, 3, 5, 12):
        for _ in range(10):
            base = rng.normal(12.0, 1.0, n)
            new = base + rng.normal(-0.3, 0.5, n)
            res = analysis.paired_test(base, new)
            t, p = _t_test_by_hand(base, new)
            assert res["t"] == pytest.approx(t, rel=1e-10) and res["p_value"] == pytest.approx(p, rel=1e-9)
            assert res["significant"] == (p < 0.05)
            assert res["mean_difference"] == pytest.approx(np.mean(new - base), rel=1e-12)


def test_significance_verdict_on_constructed_inputs():
    base = np.array([12.0, 12.5, 11.8, 12.2, 12.9])
    # new better by 1.0 +- 0.1 on every seed: t = -1.0 / (0.158 / sqrt 5) = -14, p ~ 1e-4
    better = base - np.array([1.0, 1.1, 0.9, 1.0, 1.2])
    res = analysis.paired_test(base, better)
    assert res["significant"] and res["p_value"] < 1e-3 and res["mean_difference"] < 0
    # differences +1, -1, +1, -1, +0.5: mean 0.1, s = 0.96, t = 0.23, p = 0.83
    mixed = base + np.array([1.0, -1.0, 1.0, -1.0, 0.5])
    res = analysis.paired_test(base, mixed)
    assert not res["significant"] and 0.8 < res["p_value"] < 0.86
    # either side of the line: mean difference -1, spread s; p = 0.05 at s = sqrt(5) / t_0.975,4 = 0.805
    for s, significant in ((0.7, True), (0.9, False)):
        d = -1.0 + np.array([1, -1, 1, -1, 0]) * s
        assert analysis.paired_test(base, base + d)["significant"] is significant
    # no spread of the differences: exact ranking (p = 0), or nothing to test (p = 1)
    exact = np.array([12.0, 12.5, 11.75, 12.25, 13.0])     # binary fractions: the differences are exact
    assert analysis.paired_test(exact, exact - 0.5)["p_value"] == 0.0
    assert analysis.paired_test(base, base)["p_value"] == 1.0
    assert not analysis.paired_test(base, base)["significant"]
    # one pair: no test
    assert analysis.paired_test([1.0], [2.0])["p_value"] is None
    with pytest.raises(InputError, match="new samples"):
        analysis.paired_test([1.0, 2.0], [1.0])


def test_verdict_names_significance_from_the_tests():
    e_base = [10.0, 10.0, 10.0, 10.0, 10.0, 12.0]
    e_new = [9.0, 9.5, 11.0, 9.0, 9.0, 8.0]
    base = np.array([[10.0] * 5 + [12.0 + s] for s in (0.0, 0.2, -0.1, 0.3, -0.2)])
    new_sig = base - np.array([1.0, 0.5, -1.0, 1.0, 1.0, 4.0]) + np.array([[0.01 * k] * 6 for k in range(5)])
    tests = [analysis.paired_test(base[:, i], new_sig[:, i]) for i in range(6)]
    text = compare.verdict("pi", "fuzzy_pid", e_base, e_new, tests)
    assert "on 5 of 6 branches (1, 2, 4, 5, 6)" in text
    assert "Branch 6: the difference is significant at 5 % (paired t-test over 5 seeds, p = " in text
    assert "significant on branches 1, 2, 3, 4, 5, 6 of 6" in text
    noisy = base + np.array([[3.0 * (-1) ** k] * 6 for k in range(5)])
    tests = [analysis.paired_test(base[:, i], noisy[:, i]) for i in range(6)]
    text = compare.verdict("pi", "fuzzy_pid", e_base, e_new, tests)
    assert "Branch 6: the difference is not significant at 5 %" in text and "significant on no branch" in text
    # without tests: the single-run sentence of before
    assert "Branch 6" not in compare.verdict("pi", "fuzzy_pid", e_base, e_new)


def test_noise_seeds_are_one_list_for_every_cell_and_bad_counts_are_refused():
    assert compare.noise_seeds(1) == [compare.FIRST_SEED] == [1]
    assert compare.noise_seeds(5) == [1, 2, 3, 4, 5]
    for bad in (0, -1, 2.5, True):
        with pytest.raises(InputError, match="--seeds"):
            compare.noise_seeds(bad)


def test_why_not_wilcoxon_its_smallest_p_with_five_pairs_is_one_sixteenth():
    """The reason the docs give for the t-test: with 5 seeds the exact signed-rank test
    cannot reach p < 0.05, even when the new controller wins on every seed."""
    base = np.array([12.0, 12.5, 11.8, 12.2, 12.9])
    res = stats.wilcoxon(base - np.array([1.0, 1.1, 0.9, 1.3, 1.2]), base, method="exact")
    assert res.pvalue == pytest.approx(1 / 16, abs=1e-12)
