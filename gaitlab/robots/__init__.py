"""Robot descriptions and their engine model emitters (MJCF for MuJoCo, URDF for PyBullet)."""

from gaitlab.robots.spec import BodySpec, LegSpec, LinkSpec, RobotSpec, ServoSpec, hexapod

__all__ = ["BodySpec", "LegSpec", "LinkSpec", "RobotSpec", "ServoSpec", "hexapod"]

#: The built-in robots (registered as plugins in gaitlab.plugins): name -> factory returning a RobotSpec.
ROBOTS = {"hexapod": hexapod}

__all__ += ["ROBOTS"]
