# Force distribution defaults (pusupu_dynamics.distribution).
#
# condition_number_max: a force matrix G (6x7, or 6x6 with branch 6 removed) whose
# 2-norm condition number sigma_max / sigma_min exceeds this is refused as near
# singular. G mixes force rows (dimensionless) and moment rows (metres) in SI units,
# so the number depends on that scaling; on the default geometry it stays below about
# 15 (redundant) and 40 (non-redundant) over Dou's circle and the stroke, and reaches
# 1e3 only within a few millimetres of a link becoming horizontal.
condition_number_max: 1000.0
