"""Mission files: the spec dataclasses, their checker, field specs and grid files, and the
configuration each layer takes, built from a mission."""
