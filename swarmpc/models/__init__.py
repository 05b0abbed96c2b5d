"""Motion model plugins."""
