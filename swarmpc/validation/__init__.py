"""Validation: the same MPC instances solved by every solver, and closed-loop comparisons."""
