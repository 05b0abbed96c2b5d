"""A run's result directory (results, columns) and what is computed from it: metrics, the
certificate (verify: the checks at the samples in sampled_checks, along the steps in
continuous_checks, the strict reader of trajectory.csv in recorded_flight, the verdicts in
certificate), figures and the animation. Imports every room but plugins."""
