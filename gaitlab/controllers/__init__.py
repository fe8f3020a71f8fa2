"""gaitlab controllers."""
