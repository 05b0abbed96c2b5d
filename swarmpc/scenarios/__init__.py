"""Scenario files shipped with swarmpc (``paper.toml`` is the default)."""
