"""The papers' published numbers that this package reproduces or calibrates against
(one place; printed beside our results for comparison only).

Dou et al. 2014, section 3.2 (Figs. 3, 4 and the rig measurements): the largest branch
force |F_qi| on the circle, non-redundant (branch 6 removed) and redundant (WLS) [N].
"""

DOU_PEAK_BRANCH_FORCE_N = {
    "numerical": {"non_redundant": 660.0, "wls": 350.0},
    "measured": {"non_redundant": 700.0, "wls": 380.0},
}
