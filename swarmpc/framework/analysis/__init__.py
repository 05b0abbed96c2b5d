"""A run's result directory (results, columns) and what is computed from it: metrics, the
certificate (verify), figures and the animation. Imports every room but plugins."""
