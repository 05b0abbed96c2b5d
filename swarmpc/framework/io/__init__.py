"""Scenario files: reading and writing them (scenario), generating them (generator, the course
families of courses/). Imports the core and the mission."""
