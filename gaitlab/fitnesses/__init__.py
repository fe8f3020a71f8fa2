"""Built-in fitnesses (registered in :mod:`gaitlab.plugins`): distance, slip, and the optional terms."""
