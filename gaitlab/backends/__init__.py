"""gaitlab backends."""
