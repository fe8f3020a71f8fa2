"""Analytic forward and inverse kinematics of the parametric leg (coxa yaw, femur and tibia pitch).

The leg of :mod:`gaitlab.robots.spec`, in the body frame (x forward, z up): a mount point ``m`` and an
outward yaw ``yaw``; the coxa turns the leg about the vertical (``psi = -side * q_coxa``, so positive
swings the foot forward on both sides), then the femur (length f) and the tibia (length t, joint to foot
centre) move in the vertical plane of the leg::

    r = c + f cos(q_f) - t sin(q_f - q_t)        (horizontal distance of the foot from the mount)
    z =   - f sin(q_f) - t cos(q_f - q_t)        (height of the foot centre below the mount)
    foot = m + (r cos(yaw + psi), r sin(yaw + psi), z)

At all-zero angles the femur is horizontal and the tibia vertical (r = c + f, z = -t). The inverse
kinematics inverts this in closed form: the coxa from the direction of the foot, then the planar
two-link problem of the femur and tibia, on the branch ``q_t = asin(...)`` in [-pi/2, pi/2] (the knee
above the foot: the branch of the zero pose). A point out of reach is first moved onto the workspace:
its distance from the femur joint is clipped into ``[|f - t| + margin, f + t - margin]`` along the same
direction (and a point inside the coxa's circle is pushed out to it); the joint limits are applied by
the controller afterwards (:meth:`gaitlab.api.interfaces.Controller.trajectory`). Engine-free, vectorised
over any leading batch axes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Distance [m] kept from the fully stretched and the fully folded leg when a target is out of reach.
REACH_MARGIN = 1e-3


@dataclass(frozen=True)
class LegGeometry:
    """The kinematic numbers of a robot's L legs (arrays of shape (L,) unless noted).

    Attributes:
        mount: (L, 3) mount points in the body frame [m]; yaw: outward directions [rad];
        side: +1 left, -1 right; coxa, femur, tibia: segment lengths [m] (tibia: joint to foot centre);
        present: legs still attached.
    """

    mount: np.ndarray
    yaw: np.ndarray
    side: np.ndarray
    coxa: np.ndarray
    femur: np.ndarray
    tibia: np.ndarray
    present: np.ndarray

    @classmethod
    def of(cls, robot) -> LegGeometry:
        """The geometry of a parametric robot (:class:`gaitlab.robots.spec.RobotSpec`) as it is built (so
        a shortened leg's own lengths)."""
        legs = robot.legs
        return cls(mount=np.array([leg.mount for leg in legs], dtype=float),
                   yaw=np.array([leg.yaw for leg in legs], dtype=float),
                   side=np.array([leg.side for leg in legs], dtype=float),
                   coxa=np.array([leg.coxa.length for leg in legs], dtype=float),
                   femur=np.array([leg.femur.length for leg in legs], dtype=float),
                   tibia=np.array([leg.tibia.length for leg in legs], dtype=float),
                   present=np.array([leg.present for leg in legs], dtype=bool))

    @property
    def n_legs(self) -> int:
        return int(self.yaw.size)


def forward(geom: LegGeometry, q: np.ndarray) -> np.ndarray:
    """Foot centres in the body frame for joint angles ``q``.

    Args:
        geom: the legs; q: (..., L, 3) angles (coxa, femur, tibia) [rad].

    Returns:
        (..., L, 3) foot positions [m] in the body frame.
    """
    q = np.asarray(q, dtype=float)
    qc, qf, qt = q[..., 0], q[..., 1], q[..., 2]
    r = geom.coxa + geom.femur * np.cos(qf) - geom.tibia * np.sin(qf - qt)
    z = -geom.femur * np.sin(qf) - geom.tibia * np.cos(qf - qt)
    heading = geom.yaw - geom.side * qc
    return geom.mount + np.stack([r * np.cos(heading), r * np.sin(heading), z], axis=-1)


def inverse(geom: LegGeometry, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Joint angles that put each foot centre at ``p`` (clipped onto the workspace first).

    Args:
        geom: the legs; p: (..., L, 3) foot targets in the body frame [m].

    Returns:
        (..., L, 3) angles (coxa, femur, tibia) [rad] (the coxa angle wrapped into (-pi, pi]) and
        (..., L) bool, True where the target was out of reach and was moved onto the workspace.
    """
    d = np.asarray(p, dtype=float) - geom.mount
    heading = np.arctan2(d[..., 1], d[..., 0])
    psi = np.angle(np.exp(1j * (heading - geom.yaw)))  # wrapped into (-pi, pi]
    qc = -geom.side * psi
    rr = np.hypot(d[..., 0], d[..., 1]) - geom.coxa  # along the leg from the femur joint [m]
    zz = d[..., 2]
    f, t = geom.femur, geom.tibia
    dist = np.hypot(rr, zz)
    lo, hi = np.abs(f - t) + REACH_MARGIN, f + t - REACH_MARGIN
    clipped = (dist < lo) | (dist > hi)
    safe = np.where(dist > 1e-12, dist, 1.0)
    scale = np.where(clipped, np.clip(dist, lo, hi) / safe, 1.0)
    rr = np.where(dist > 1e-12, rr * scale, lo)  # a target on the joint itself: straight out
    zz = zz * scale
    dist = np.hypot(rr, zz)
    s = np.clip((dist * dist - f * f - t * t) / (2.0 * f * t), -1.0, 1.0)
    qt = np.arcsin(s)
    beta = qt - 0.5 * np.pi  # the tibia's direction relative to the femur's
    qf = -(np.arctan2(zz, rr) - np.arctan2(t * np.sin(beta), f + t * np.cos(beta)))
    return np.stack([qc, qf, qt], axis=-1), clipped


__all__ = ["LegGeometry", "REACH_MARGIN", "forward", "inverse"]
