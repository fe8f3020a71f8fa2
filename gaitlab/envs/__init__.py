"""Gymnasium environments of gaitlab robots (needs the ``rl`` extra: gymnasium).

Importing this module registers ``gaitlab/Walk-v0`` (:class:`gaitlab.envs.walk.WalkEnv`). ``import gaitlab``
registers it too, as soon as gymnasium is imported (before or after gaitlab), and
``gymnasium.make("gaitlab.envs:gaitlab/Walk-v0", ...)`` imports this module itself.
"""

from __future__ import annotations

ENV_ID = "gaitlab/Walk-v0"


def register_envs() -> None:
    """Register gaitlab's environments with gymnasium (idempotent)."""
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point="gaitlab.envs.walk:make_walk_env", disable_env_checker=False)


register_envs()
