"""Experiments over many runs: controller comparisons, the plant-sensitivity study, gain tuning, and Dask task distribution."""
