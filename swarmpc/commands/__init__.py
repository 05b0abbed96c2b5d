"""Implementations of the ``swarmpc`` subcommands (one module per group)."""
