# Force distribution defaults (pusupu_dynamics.distribution).
#
# condition_number_max: a force matrix G (6x7, or 6x6 with branch 6 removed) whose
# 2-norm condition number sigma_max / sigma_min exceeds this is refused as near
# singular. G mixes force rows (dimensionless) and moment rows (metres) in SI units,
# so the number depends on that scaling. On the default geometry it stays below 10
# (6x7) and 17 (6x6, branch 6 removed) on Dou's circle; 1000 leaves two orders of
# magnitude for other trajectories while refusing poses where a unit of generalized
# force needs ~1000 times more branch force in one direction than in another.
condition_number_max: 1000.0
