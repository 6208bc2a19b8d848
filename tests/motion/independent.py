"""An independent check of recorded joints: the URDF's collision meshes as Coal's BVH
triangle meshes (not pbd's convex hulls, not pbd's scene), against boxes, with every
pair of a moving link and an obstacle, and the links' own pairs pbd checks."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import coal
import numpy as np
import pinocchio as pin

from pbd.control.robot import RobotModel
from pbd.motion.paths import through


def colliding_states(
    robot: RobotModel,
    boxes: Sequence[tuple[tuple[float, float, float], np.ndarray]],
    joints: Iterable[np.ndarray],
    self_pairs: Sequence[tuple[int, int]] = (),
) -> int:
    """How many of ``joints`` (re-sampled at 0.01 rad) put a link into a box or a link."""
    urdf = robot.urdf
    assert urdf is not None
    model = robot.model
    geometry = pin.buildGeomFromUrdf(
        model, str(urdf), pin.COLLISION, package_dirs=[str(urdf.parent)]
    )
    links = list(range(len(geometry.geometryObjects)))
    moving = [i for i in links if geometry.geometryObjects[i].parentJoint > 0]
    for k, (size, pose) in enumerate(boxes):
        obj = pin.GeometryObject(f"box{k}", 0, 0, pin.SE3(pose), coal.Box(*size))
        index = geometry.addGeometryObject(obj)
        for i in moving:
            geometry.addCollisionPair(pin.CollisionPair(i, index))
    for a, b in self_pairs:
        if a in links and b in links:
            geometry.addCollisionPair(pin.CollisionPair(a, b))
    data, gd = model.createData(), pin.GeometryData(geometry)
    count = 0
    for q in through(list(joints)):
        pin.updateGeometryPlacements(model, data, geometry, gd, q)
        count += bool(pin.computeCollisions(geometry, gd, True))
    return count
