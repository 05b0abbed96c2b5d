"""Obstacle primitives: sphere, cylinder (finite or infinite height), hemisphere."""
