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
    import importlib.machinery

    class _AfterGymnasium(importlib.abc.MetaPathFinder):
        """Finds gymnasium as the path finder does, with a loader that registers gaitlab's environments after
        gymnasium's own code ran; it leaves ``sys.meta_path`` once that happened (a spec looked up without
        an import, e.g. ``importlib.util.find_spec``, changes nothing)."""

        def find_spec(self, name, path=None, target=None):
            if name != "gymnasium":
                return None
            spec = importlib.machinery.PathFinder.find_spec(name, path)
            if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
                return spec
            run = spec.loader.exec_module
            finder = self

            def exec_module(module):
                run(module)
                if finder in sys.meta_path:
                    sys.meta_path.remove(finder)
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
