"""gaitlab reports."""
