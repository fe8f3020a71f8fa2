"""gaitlab: evolve and learn gaits for damaged legged robots on MuJoCo and PyBullet.

The package root stays import-light: engines are imported only when a backend is built.
"""

__version__ = "0.1.0"
