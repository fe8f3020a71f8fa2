"""gaitlab defects."""
