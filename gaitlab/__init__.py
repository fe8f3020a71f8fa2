"""gaitlab: evolve and learn gaits for damaged legged robots on MuJoCo and PyBullet.

The package root stays import-light: engines are imported only when a backend is built, and gymnasium only
by :mod:`gaitlab.envs`, which registers ``gaitlab/Walk-v0`` when it is imported (``gymnasium.make(
"gaitlab.envs:gaitlab/Walk-v0")`` imports it; docs/gymnasium.md).
"""

__version__ = "0.1.0"
