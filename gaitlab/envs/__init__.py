"""Gymnasium environments of gaitlab robots (needs the ``rl`` extra: gymnasium).

Importing this module registers ``gaitlab/Walk-v0`` (:class:`gaitlab.envs.walk.WalkEnv`), Gymnasium's own
convention for a third-party environment in Gymnasium 1.x, which loads no plugins:
``gymnasium.make("gaitlab.envs:gaitlab/Walk-v0", ...)`` imports this module and then makes the environment.
Gymnasium 0.29 also loads the ``gymnasium.envs`` entry points when it is imported; gaitlab declares
``gaitlab = "gaitlab.envs:register_envs"`` there (the entry point's name is the namespace), so under 0.29
``gymnasium.make("gaitlab/Walk-v0")`` works with no import at all.

Only ``gymnasium.envs.registration`` is imported here: under 0.29 this module is imported while gymnasium
itself is still being imported.
"""

from __future__ import annotations

#: The id of the walking environment (namespace ``gaitlab``).
ENV_ID = "gaitlab/Walk-v0"


def register_envs() -> None:
    """Register gaitlab's environments with gymnasium (idempotent): the ``gymnasium.envs`` entry point of
    Gymnasium 0.29, called by this module's import too."""
    from gymnasium.envs.registration import register, registry

    if ENV_ID not in registry:
        register(id=ENV_ID, entry_point="gaitlab.envs.walk:make_walk_env", disable_env_checker=False)


register_envs()
