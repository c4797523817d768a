"""MuJoCo for physics, whatever ``MUJOCO_GL`` says.

MuJoCo's bindings check ``MUJOCO_GL`` when they are imported and refuse to load at all when
it holds a value they do not know, although physics needs no OpenGL. So the first import
happens here: a value MuJoCo would reject is hidden (``disable``) during the import and
restored right after, and only rendering (`marta.reporting.video.require_gl`) reports it.
"""

from __future__ import annotations

import os

# What mujoco/rendering/classic/gl_context.py accepts on Linux.
_ACCEPTED = frozenset(
    (
        "",
        "disable",
        "disabled",
        "off",
        "false",
        "0",
        "enable",
        "enabled",
        "on",
        "true",
        "1",
        "glfw",
        "glx",
        "egl",
        "osmesa",
    )  # fmt: skip
)
_value = os.environ.get("MUJOCO_GL")
if _value is not None and _value.lower().strip() not in _ACCEPTED:
    os.environ["MUJOCO_GL"] = "disable"
    try:
        import mujoco
    finally:
        os.environ["MUJOCO_GL"] = _value
else:
    import mujoco

__all__ = ["mujoco"]
