"""Terrain windows: a bump layout simulated with only the bumps the robot can reach.

A bump layout is ~1,300 static box geoms. MuJoCo computes every geom's world pose and
sweeps it through the collision phases on every physics step, so a step on a layout costs
1.24-1.42x the flat floor's (RESULTS §31, `benchmarks/scene_cost.py`), although the robot
only ever touches the few bumps under its feet.

`TerrainWindows` cuts the scene's floor into square tiles of `TILE_M` and compiles, per
tile, the scene with only the static geoms that a robot whose root body is in that tile
could touch: those within the robot's reach (`robot_reach`) of the tile, plus `SLACK_M`
for the distance the root can move in one control period. The `Simulator` steps the
window of the tile its root body is in and moves to another one (``mj_getState`` /
``mj_setState``: time, qpos, qvel, act, the solver's warm start, ctrl, applied forces) when
the root has left it. A geom left out of a window cannot touch the robot there, so no
contact is lost; the contacts that remain are generated in the same order, and a trial
is bit-identical to the whole scene's (`tests/test_windows.py` walks trials across tiles on
every training layout and compares every logged value).
"""

from __future__ import annotations

import math
import os
import tempfile
import time
import xml.etree.ElementTree as ET
from collections import OrderedDict
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np

from marta._mujoco import mujoco

#: Side of a tile [m]. Smaller tiles keep fewer bumps per window but are left more often
#: (each move copies the state, ~10 µs) and compile more windows (~10-20 ms each, once per
#: simulator).
TILE_M = 1.0
#: Prefix of a window's file while it compiles (beside the scene's, then removed).
WINDOW_PREFIX = ".window-"
#: Age after which a window file is a killed process's leftover [s]: one exists for the
#: ~15 ms of its compile, so no live process's file is ever this old.
STALE_WINDOW_S = 600.0
#: How far the root body may move in one control period [m]: 0.25 m in 4 ms is 62 m/s,
#: which only a diverged simulation reaches.
SLACK_M = 0.25
#: Fewest bounded static geoms for which a scene is simulated in windows; below it the
#: whole scene is cheap enough.
MIN_GEOMS = 200
#: Windows kept compiled per simulator (least recently used dropped first).
CACHE_SIZE = 64

_STATE = int(mujoco.mjtState.mjSTATE_INTEGRATION)


class Window(NamedTuple):
    """One tile's compiled window.

    Attributes:
        model: The scene with only the static geoms that can be reached from the tile.
        data: Its own data (the simulator moves its state in and out).
        friction: Its geoms' sliding friction as compiled, before any perturbation [-].
    """

    model: mujoco.MjModel
    data: mujoco.MjData
    friction: np.ndarray


def robot_reach(model: mujoco.MjModel, root: int) -> float:
    """The farthest any point of a body below `root` can be from the root's origin [m].

    Every joint under the root turns (hinge or ball), so a point's distance from the root is
    at most the sum of the body offsets along its chain plus its geom's offset, bounding
    radius and contact margin, whatever the joint angles.

    Raises:
        ValueError: a slide joint under the root, which could carry a body farther.
    """
    slide = int(mujoco.mjtJoint.mjJNT_SLIDE)
    reach = 0.0
    for g in range(model.ngeom):
        b = int(model.geom_bodyid[g])
        if b == 0:
            continue
        r = float(np.linalg.norm(model.geom_pos[g]) + model.geom_rbound[g] + model.geom_margin[g])
        while b != root:
            if b == 0:
                break  # another tree than the root's
            for j in range(model.body_jntadr[b], model.body_jntadr[b] + model.body_jntnum[b]):
                if model.jnt_type[j] == slide:
                    raise ValueError(f"slide joint {model.joint(j).name!r} under the root")
            r += float(np.linalg.norm(model.body_pos[b]))
            b = int(model.body_parentid[b])
        else:
            reach = max(reach, r)
    return reach


class TerrainWindows:
    """The windows of one scene file (see the module docstring).

    Args:
        path: The scene file (windows are compiled from files beside it).
        root: The XML tree of the scene (its ``worldbody``'s own ``geom`` children are the
            candidates to leave out).
        model: The whole scene, compiled.
        root_body: The robot's root body id (its free joint's body).
        load: Compiles a scene file as the whole scene was (`sim.simulator.load_model`,
            which sets the physics step); passed in, as the simulator imports this module.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        root: ET.Element,
        model: mujoco.MjModel,
        root_body: int,
        load: Callable[[str], mujoco.MjModel],
    ) -> None:
        self._dir = str(Path(path).resolve().parent)
        remove_stale_windows(self._dir)
        self._xml = root
        world = root.find("worldbody")
        assert world is not None
        self._world = world
        # The worldbody's children in document order: a window leaves some geoms out and
        # keeps the others' order, so their ids keep the scene's relative order.
        self._children = list(world)
        self._load = load
        plane = int(mujoco.mjtGeom.mjGEOM_PLANE)
        elems, centers, radii = [], [], []
        for el in self._world.findall("geom"):
            gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, el.get("name") or "")
            if gid < 0 or model.geom_bodyid[gid] != 0 or model.geom_type[gid] == plane:
                continue  # unnamed, or unbounded: kept in every window
            elems.append(el)
            centers.append(model.geom_pos[gid, :2])
            radii.append(model.geom_rbound[gid] + model.geom_margin[gid])
        self._elems = elems
        self._xy = np.array(centers, dtype=np.float64).reshape(-1, 2)
        self._r = np.array(radii, dtype=np.float64)
        #: The robot's root body, whose position picks the tile.
        self.root_body = root_body
        #: Distance from a tile within which a geom is kept [m] (plus its own radius).
        self.margin = robot_reach(model, root_body) + SLACK_M
        self._cache: OrderedDict[tuple[int, int], Window] = OrderedDict()

    @classmethod
    def of(
        cls,
        path: str | os.PathLike[str],
        model: mujoco.MjModel,
        load: Callable[[str], mujoco.MjModel],
    ) -> TerrainWindows | None:
        """Windows for the scene at `path`, or None where they would not pay or not apply.

        `model` is the scene compiled by `load`, which compiles every window the same way.

        None for fewer than `MIN_GEOMS` bounded static geoms, a robot without one free
        root body, a slide joint, a scene file this module cannot read back, or one in a
        folder where it cannot write a window's file.
        """
        free = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
        # Counted on the model first, so that a small scene's file is never parsed; the
        # candidates (named geoms of the worldbody itself) are counted again below.
        statics = int(np.count_nonzero(
            (model.geom_bodyid == 0) & (model.geom_type != mujoco.mjtGeom.mjGEOM_PLANE)
        ))  # fmt: skip
        if len(free) != 1 or statics < MIN_GEOMS:
            return None
        try:
            root = ET.parse(path).getroot()
        except (OSError, ET.ParseError):
            return None
        if root.find("worldbody") is None:
            return None
        try:
            windows = cls(path, root, model, int(model.jnt_bodyid[free[0]]), load)
            if len(windows._elems) < MIN_GEOMS:
                return None
            # A scene whose folder cannot take the window's file is simulated whole.
            windows.window(windows.tile(0.0, 0.0))
        except (ValueError, OSError):
            return None
        return windows

    def tile(self, x: float, y: float) -> tuple[int, int]:
        """The tile holding the point (x, y) [m]."""
        return (math.floor(x / TILE_M), math.floor(y / TILE_M))

    @staticmethod
    def bounds(tile: tuple[int, int]) -> tuple[float, float, float, float]:
        """The tile's (x low, x high, y low, y high) [m]."""
        x0, y0 = tile[0] * TILE_M, tile[1] * TILE_M
        return (x0, x0 + TILE_M, y0, y0 + TILE_M)

    def kept(self, tile: tuple[int, int]) -> np.ndarray:
        """Which candidate geoms the tile's window keeps (bool per candidate)."""
        x0, x1, y0, y1 = self.bounds(tile)
        # Distance from each geom's centre to the tile, per axis (0 inside it).
        dx = np.maximum(np.maximum(x0 - self._xy[:, 0], self._xy[:, 0] - x1), 0.0)
        dy = np.maximum(np.maximum(y0 - self._xy[:, 1], self._xy[:, 1] - y1), 0.0)
        return np.hypot(dx, dy) <= self.margin + self._r

    def window(self, tile: tuple[int, int]) -> Window:
        """The tile's window, compiled once per `TerrainWindows` (while cached)."""
        w = self._cache.get(tile)
        if w is not None:
            self._cache.move_to_end(tile)
            return w
        keep = self.kept(tile)
        dropped = {id(el) for el, k in zip(self._elems, keep, strict=True) if not k}
        self._world[:] = [el for el in self._children if id(el) not in dropped]
        try:
            text = ET.tostring(self._xml, encoding="unicode")
        finally:
            self._world[:] = self._children
        # Compiled from a file beside the scene's, so that its relative paths (the robot's
        # include) resolve as the scene's do.
        fd, tmp = tempfile.mkstemp(suffix=".xml", prefix=WINDOW_PREFIX, dir=self._dir)
        try:
            with os.fdopen(fd, "w") as f:
                f.write(text)
            m = self._load(tmp)
        finally:
            os.unlink(tmp)
        w = Window(m, mujoco.MjData(m), m.geom_friction[:, 0].copy())
        self._cache[tile] = w
        if len(self._cache) > CACHE_SIZE:
            self._cache.popitem(last=False)
        return w


def remove_stale_windows(folder: str | os.PathLike[str], now: float | None = None) -> int:
    """Remove the window files a killed process left in `folder`; return how many.

    A window's file lives only while it compiles, and is removed in a ``finally``; a
    process killed in those milliseconds (SIGKILL, a lost machine) leaves it beside the
    user's scene. Files older than `STALE_WINDOW_S` are such leftovers. `now`: the clock
    to judge by [s since the epoch] (default: the current time).
    """
    now = time.time() if now is None else now
    removed = 0
    for p in Path(folder).glob(f"{WINDOW_PREFIX}*.xml"):
        try:
            if now - p.stat().st_mtime > STALE_WINDOW_S:
                p.unlink()
                removed += 1
        except OSError:  # another process removed it first, or the folder is read-only
            continue
    return removed


def move_state(
    src: tuple[mujoco.MjModel, mujoco.MjData], dst: tuple[mujoco.MjModel, mujoco.MjData]
) -> None:
    """Copy the simulation state (MuJoCo's integration state) from `src` into `dst`.

    The two models must hold the same bodies, joints and actuators (a window and its
    scene); their static geoms may differ.
    """
    n = mujoco.mj_stateSize(src[0], _STATE)
    buf = np.empty(n)
    mujoco.mj_getState(src[0], src[1], buf, _STATE)
    mujoco.mj_setState(dst[0], dst[1], buf, _STATE)
