"""Scenario files: reading them (scenario: the public readers; sections: each section
validated; overrides: the ``--set`` language; shipped: the scenarios shipped with swarmpc),
writing them (toml_writer), generating them (generator, the course families of courses/).
Imports the core and the mission."""
