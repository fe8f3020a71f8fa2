"""gaitlab optimizers."""
