"""Obstacle primitives: sphere, cylinder (finite or infinite height), hemisphere, box
(rotated about the vertical), wall (with openings); groups of touching obstacles."""
