"""Example gaitlab plugin package (see README.md)."""
