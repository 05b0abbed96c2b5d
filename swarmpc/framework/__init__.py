"""The parts every plugin plugs into (imports no plugin module by name)."""
