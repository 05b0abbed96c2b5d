"""The core: the problem definition and the plugin seam (protocols, registries, the math
vocabulary, settings, errors); what every plugin may import. Imports nothing above it."""
