"""Robot descriptions and their engine model emitters (MJCF for MuJoCo, URDF for PyBullet)."""

from gaitlab.robots.spec import (
           BodySpec,
           LegSpec,
           LinkSpec,
           RobotSpec,
           ServoSpec,
           hexapod,
           octopod,
           quadruped,
           resized,
)

__all__ = ["BodySpec", "LegSpec", "LinkSpec", "RobotSpec", "ServoSpec", "hexapod", "octopod",
           "quadruped", "resized"]

#: The built-in robots (registered as plugins in gaitlab.plugins): name -> factory returning a RobotSpec.
ROBOTS = {"hexapod": hexapod, "quadruped": quadruped, "octopod": octopod}

__all__ += ["ROBOTS"]
