"""Built-in behaviour measures (registered in :mod:`gaitlab.plugins`)."""
