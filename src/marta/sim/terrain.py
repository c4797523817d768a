"""The ground under the robot: its height anywhere, for placement and fall detection.

The terrain is every collidable geom of the world body (a scene's floor, its tilted planes,
its boxes). The shipped flat floor (one horizontal plane at z = 0) is recognised and answers
0 without any work, so the default scene's stepping is unchanged; any other terrain answers
by casting a ray straight down onto the geoms under the point.
"""

from __future__ import annotations

import math

import numpy as np

from marta._mujoco import mujoco

_START_Z = 50.0  # rays start this high [m]: above any terrain a scene may hold
_DOWN = np.array([0.0, 0.0, -1.0])


class Terrain:
    """The static ground of a compiled model.

    Args:
        model: The compiled model (its world-body geoms are the terrain).
        data: Data after `mj_forward` (for the geoms' world poses).
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData):
        ids = [
            i
            for i in range(model.ngeom)
            if model.geom_bodyid[i] == 0 and (model.geom_contype[i] or model.geom_conaffinity[i])
        ]
        self._ids = np.array(ids, dtype=np.intp)
        self._type = model.geom_type[self._ids].copy()
        self._pos = data.geom_xpos[self._ids].copy()
        self._mat = data.geom_xmat[self._ids].copy()
        self._size = model.geom_size[self._ids].copy()
        plane = int(mujoco.mjtGeom.mjGEOM_PLANE)
        self.is_flat = (
            len(ids) == 1
            and self._type[0] == plane
            and abs(self._pos[0, 2]) < 1e-12
            and abs(self._mat[0, 8] - 1.0) < 1e-12
        )
        # Horizontal extent of each bounded geom (planes are unbounded): a ray only needs
        # the geoms whose box contains the point.
        n = len(ids)
        self._lo = np.full((n, 2), -math.inf)
        self._hi = np.full((n, 2), math.inf)
        top = -math.inf
        for k in range(n):
            if self._type[k] == plane:
                r = self._mat[k].reshape(3, 3)
                # a tilted plane has no highest point; a horizontal one is at its z
                top = max(top, self._pos[k, 2] if abs(r[2, 2] - 1.0) < 1e-12 else math.inf)
                continue
            rb = float(model.geom_rbound[self._ids[k]])
            self._lo[k] = self._pos[k, :2] - rb
            self._hi[k] = self._pos[k, :2] + rb
            if self._type[k] == int(mujoco.mjtGeom.mjGEOM_BOX):
                # vertical half extent of the box in its pose
                half = float(np.abs(self._mat[k].reshape(3, 3)[2]) @ self._size[k])
            else:
                half = rb
            top = max(top, self._pos[k, 2] + half)
        #: Highest point of the terrain [m] (inf with a tilted plane): above it, no ray.
        self.max_top = top if n else 0.0
        self._pnt = np.zeros(3)

    def height(self, x: float, y: float) -> float:
        """Height of the ground under (x, y) [m] (the highest surface hit straight down)."""
        if self.is_flat:
            return 0.0
        pnt = self._pnt
        pnt[0], pnt[1], pnt[2] = x, y, _START_Z
        best = -math.inf
        for k in np.flatnonzero(
            (self._lo[:, 0] <= x) & (x <= self._hi[:, 0])
            & (self._lo[:, 1] <= y) & (y <= self._hi[:, 1])
        ):  # fmt: skip
            dist = mujoco.mju_rayGeom(
                self._pos[k], self._mat[k], self._size[k], pnt, _DOWN, int(self._type[k])
            )
            if dist >= 0.0:
                best = max(best, _START_Z - dist)
        return best if best > -math.inf else 0.0
