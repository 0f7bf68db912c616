"""The papers' published numbers that pusupu reproduces or calibrates against (the one
place; printed beside our results for comparison, never used in a computation except
the calibration that is checked against them).

Dou et al. 2014, section 3.2 (Figs. 3, 4 and the rig measurements): the largest branch
force |F_qi| on the circle, non-redundant (branch 6 removed) and redundant (WLS) [N].
"""

DOU_PEAK_BRANCH_FORCE_N = {
    "numerical": {"non_redundant": 660.0, "wls": 350.0},
    "measured": {"non_redundant": 700.0, "wls": 380.0},
}

#: Dou et al. 2014, section 3.2: where the numbers above come from
DOU_SOURCE = "Dou et al. 2014, sections 3.2 and 4"

#: Wen et al. 2017, section IV (Figs. 16, 23): the band of the position errors on the
#: circle [mm], by position controller
WEN_POSITION_ERROR_MM = {"three_loop": [-1.5, -1.0], "imc": [-0.15, 0.1]}
WEN_POSITION_SOURCE = "Wen et al. 2017, section IV (Figs. 16, 23)"

#: Wen et al. 2017, Tables III and IV: mean force errors per branch [N] and improvements [%]
WEN_TABLE_III = {"base_label": "E_T (PI)", "new_label": "E_F (fuzzy-PID)",
                 "E_base_N": [45.60, 46.54, 43.97, 46.49, 41.75, 43.41],
                 "E_new_N": [37.12, 23.00, 36.78, 19.79, 37.13, 14.53],
                 "I_imp_pct": [18.60, 50.53, 16.35, 57.80, 11.07, 66.28]}
WEN_TABLE_IV = {"base_label": "E_F (fuzzy-PID)", "new_label": "E_FF (FOFPID)",
                "E_base_N": [37.12, 23.00, 36.78, 19.79, 37.13, 14.53],
                "E_new_N": [35.12, 14.01, 35.17, 6.96, 35.53, 1.92],
                "I_imp_pct": [2.57, 38.79, 2.59, 64.6, 4.54, 86.83]}
