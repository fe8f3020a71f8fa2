"""Robot descriptions and their engine model emitters (MJCF for MuJoCo, URDF for PyBullet)."""

from gaitlab.robots.spec import BodySpec, LegSpec, LinkSpec, RobotSpec, ServoSpec, hexapod

__all__ = ["BodySpec", "LegSpec", "LinkSpec", "RobotSpec", "ServoSpec", "hexapod"]

#: Named robots: name -> factory returning a RobotSpec.
ROBOTS = {"hexapod": hexapod}

__all__ += ["ROBOTS"]
