"""gaitlab: evolve and learn gaits for damaged legged robots on MuJoCo and PyBullet.

The package root stays import-light: engines are imported only when a backend is built, and gymnasium
only when the user imports it (``gaitlab/Walk-v0`` is registered then, see :mod:`gaitlab.envs`).
"""

__version__ = "0.1.0"


def _register_gymnasium_envs() -> None:
    """Register ``gaitlab/Walk-v0`` now if gymnasium is imported, else right after its first import."""
    import sys

    if "gymnasium" in sys.modules:
        _register_now()
        return
    import importlib.abc
    import importlib.util

    class _AfterGymnasium(importlib.abc.MetaPathFinder):
        """Wraps gymnasium's loader once so that gaitlab's environments are registered after it ran."""

        def find_spec(self, name, path=None, target=None):
            if name != "gymnasium":
                return None
            sys.meta_path.remove(self)
            spec = importlib.util.find_spec(name)
            if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
                return spec
            run = spec.loader.exec_module

            def exec_module(module):
                run(module)
                _register_now()

            spec.loader.exec_module = exec_module
            return spec

    sys.meta_path.insert(0, _AfterGymnasium())


def _register_now() -> None:
    try:
        from gaitlab.envs import register_envs
    except Exception:  # a broken gymnasium must not break 'import gaitlab'
        return
    register_envs()


_register_gymnasium_envs()
