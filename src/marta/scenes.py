"""Scene files for walking off the flat floor: slopes, bumps, other contact models.

Each function returns the text of an MJCF scene that includes the robot (`sim.ROBOT_XML`,
by absolute path) and brings its own floor, terrain and ``<option>``s, as ``marta walk
--scene FILE`` takes it; `write_scene` saves it atomically. Random terrain is drawn from an
explicit seed, so the same arguments always give the same file.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from marta.atomic import atomic_write_text
from marta.errors import MartaInputError

#: Slope directions: the way the ground rises, seen from the robot (it walks along +x).
SLOPE_DIRECTIONS = ("up", "down", "left", "right")
#: Where random bumps are scattered [m] (x from, x to, half width in y): the robot's path.
BUMP_AREA = (-0.6, 10.0, 1.5)
#: Half side of the square around the start that stays flat [m], so trials start standing.
CLEAR_START = 0.15

_OPTIONS = (
    '<option timestep="0.002" integrator="implicitfast" cone="{cone}" impratio="{impratio:g}" '
    'iterations="{iterations}" ls_iterations="{ls_iterations}" tolerance="1e-8"{override}>\n'
    '    <flag energy="disable"{flag}/>\n'
    "  </option>"
)
_SCENE = """<!-- {title} (written by marta.scenes) -->
<mujoco model="marta_{name}">
  <include file="{robot}"/>

  {options}
  <size memory="{memory}"/>

  <visual>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.6 0.6 0.6" specular="0 0 0"/>
    <global offwidth="1280" offheight="960"/>
    <quality shadowsize="0"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.84 0.86" rgb2="0.68 0.71 0.74"
             width="512" height="512" mark="edge" markrgb="0.5 0.5 0.5"/>
    <material name="grid" texture="grid" texrepeat="1 1" texuniform="true" reflectance="0"/>
    <material name="bump" rgba="0.55 0.42 0.30 1"/>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.92 0.94 0.97" rgb2="0.6 0.7 0.8"
             width="256" height="256"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 4" dir="0 0 -1" directional="true" castshadow="false"/>
{terrain}
  </worldbody>
</mujoco>
"""
_FLOOR = (
    '    <geom name="floor" type="plane" size="0 0 0.05" material="grid" contype="1" '
    'conaffinity="0" condim="3" friction="1.0 0.005 0.0001"{zaxis}/>'
)


def _robot_xml() -> str:
    from marta.sim import ROBOT_XML

    return str(Path(ROBOT_XML).resolve())


def _scene(
    name: str,
    title: str,
    terrain: str,
    cone: str = "pyramidal",
    impratio: float = 1.0,
    solref_scale: float = 1.0,
    memory: str = "8M",
    iterations: int = 30,
    ls_iterations: int = 10,
) -> str:
    override = flag = ""
    if solref_scale != 1.0:
        # MuJoCo's default contact time constant is 0.02 s; the override applies to all.
        override = f' o_solref="{0.02 * solref_scale:g} 1"'
        flag = ' override="enable"'
    options = _OPTIONS.format(
        cone=cone, impratio=impratio, override=override, flag=flag, iterations=iterations,
        ls_iterations=ls_iterations,
    )  # fmt: skip
    return _SCENE.format(
        name=name, title=title, robot=_robot_xml(), options=options, memory=memory,
        terrain=terrain,
    )  # fmt: skip


def flat() -> str:
    """The shipped flat floor, as a standalone scene file."""
    return _scene("flat", "flat floor", _FLOOR.format(zaxis=""))


def slope(degrees: float, direction: str = "up") -> str:
    """A planar floor tilted by `degrees`, rising in `direction` (the robot walks along +x).

    Args:
        degrees: Inclination [deg], in [0, 30].
        direction: "up" (rises ahead), "down", "left" (rises to the robot's left), "right".

    Raises:
        MartaInputError: out-of-range inclination or unknown direction.
    """
    if not 0.0 <= degrees <= 30.0:
        raise MartaInputError(f"slope = {degrees} deg is outside [0, 30]")
    if direction not in SLOPE_DIRECTIONS:
        raise MartaInputError(
            f"slope direction = {direction!r}; allowed: {', '.join(SLOPE_DIRECTIONS)}"
        )
    s, c = math.sin(math.radians(degrees)), math.cos(math.radians(degrees))
    # The floor's normal: a plane through the origin with normal n rises where n's
    # horizontal part points away from.
    n = {"up": (-s, 0.0, c), "down": (s, 0.0, c), "left": (0.0, -s, c), "right": (0.0, s, c)}
    zaxis = ' zaxis="{:.12g} {:.12g} {:.12g}"'.format(*n[direction])
    return _scene(
        f"slope_{direction}_{degrees:g}",
        f"{degrees:g} deg slope, rising {direction}",
        _FLOOR.format(zaxis=zaxis),
    )


def bumps(
    height_mm: float,
    seed: int,
    coverage: float = 0.2,
    width_m: tuple[float, float] = (0.04, 0.10),
) -> str:
    """A flat floor strewn with seeded random boxes of one height.

    Boxes are `width_m` wide (uniform, each side drawn separately), randomly yawed, placed
    uniformly over `BUMP_AREA` until their summed area is `coverage` of it; the square of
    half side `CLEAR_START` around the start stays clear.

    Args:
        height_mm: Box height [mm], in (0, 50].
        seed: Seed of the layout (an integer >= 0).
        coverage: Fraction of the area covered, in (0, 0.8].
        width_m: Range of box sides [m].

    Raises:
        MartaInputError: a value out of range.
    """
    if not 0.0 < height_mm <= 50.0:
        raise MartaInputError(f"bump height = {height_mm} mm is outside (0, 50]")
    if not 0.0 < coverage <= 0.8:
        raise MartaInputError(f"bump coverage = {coverage} is outside (0, 0.8]")
    lo, hi = width_m
    if not 0.005 <= lo <= hi <= 1.0:
        raise MartaInputError(f"bump widths = {width_m} m must satisfy 0.005 <= min <= max <= 1")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise MartaInputError(f"bump seed = {seed!r} must be an integer >= 0")
    rng = np.random.default_rng(seed)
    x0, x1, hy = BUMP_AREA
    area = (x1 - x0) * 2 * hy
    h = height_mm / 1000.0
    lines = [_FLOOR.format(zaxis="")]
    covered, k = 0.0, 0
    while covered < coverage * area:
        sx, sy = rng.uniform(lo, hi, 2)
        x, y = rng.uniform(x0, x1), rng.uniform(-hy, hy)
        yaw = rng.uniform(0.0, math.pi)
        reach = 0.5 * math.hypot(sx, sy)
        if abs(x) < CLEAR_START + reach and abs(y) < CLEAR_START + reach:
            continue
        lines.append(
            f'    <geom name="bump{k}" type="box" pos="{x:.4f} {y:.4f} {h / 2:.5f}" '
            f'size="{sx / 2:.4f} {sy / 2:.4f} {h / 2:.5f}" euler="0 0 {yaw:.4f}" '
            'material="bump" contype="1" conaffinity="0" condim="3" '
            'friction="1.0 0.005 0.0001"/>'
        )
        covered += sx * sy
        k += 1
    return _scene(
        f"bumps_{height_mm:g}mm_s{seed}",
        f"{k} random {height_mm:g} mm bumps, {coverage:.0%} of the path, seed {seed}",
        "\n".join(lines),
        memory="64M",
    )


#: Solver iterations of the contact variants. The shipped scene's 30 are sometimes used up
#: on the flat floor (raising them moves the shipped gait's 35 s walks by < 1 mm), and with
#: the elliptic cone at impratio 10 they are not enough: the unconverged contact forces let
#: the standing robot's feet creep sideways until it falls (3 of 6 seeds within 5 s, waist
#: fixed); with 100 it stands (6/6). A variant should change the contact model, not how
#: well it is solved.
CONTACT_ITERATIONS = 100


def contact(cone: str = "elliptic", impratio: float = 10.0, solref_scale: float = 1.0) -> str:
    """The flat floor under another contact model (solved with `CONTACT_ITERATIONS`).

    Args:
        cone: "pyramidal" (the shipped scene's) or "elliptic" friction cone.
        impratio: Frictional-to-normal impedance ratio (higher: less slip), in [1, 100].
        solref_scale: Contact time constant relative to MuJoCo's default 0.02 s (2: twice
            as soft), in [0.25, 10].

    Raises:
        MartaInputError: a value out of range.
    """
    if cone not in ("pyramidal", "elliptic"):
        raise MartaInputError(f"cone = {cone!r}; allowed: pyramidal, elliptic")
    if not 1.0 <= impratio <= 100.0:
        raise MartaInputError(f"impratio = {impratio} is outside [1, 100]")
    if not 0.25 <= solref_scale <= 10.0:
        raise MartaInputError(f"solref scale = {solref_scale} is outside [0.25, 10]")
    return _scene(
        f"contact_{cone}_i{impratio:g}_s{solref_scale:g}",
        f"flat floor, {cone} cone, impratio {impratio:g}, contact time constant x{solref_scale:g}",
        _FLOOR.format(zaxis=""),
        cone=cone,
        impratio=impratio,
        solref_scale=solref_scale,
        iterations=CONTACT_ITERATIONS,
        ls_iterations=CONTACT_ITERATIONS // 2,
    )


def write_scene(text: str, path: str | os.PathLike[str]) -> Path:
    """Write a scene file atomically, including the robot by a path relative to it.

    A relative include keeps a folder of scenes usable wherever the checkout (or the
    installed package) and the folder move together, e.g. scenes committed with results.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    robot = _robot_xml()
    rel = os.path.relpath(robot, path.parent.resolve())
    return atomic_write_text(path, text.replace(f'file="{robot}"', f'file="{rel}"'))
