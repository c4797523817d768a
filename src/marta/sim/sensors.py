"""The sensor model: encoder quantisation and IMU Euler angles, computed in place.

Numpy and libm; the `Simulator` owns the buffers and calls these every control step.
"""

from __future__ import annotations

import math
import struct

import numpy as np

#: Encoder resolution of the Dynamixel servos: 4096 steps per revolution [rad].
ENCODER_RESOLUTION_RAD = 2.0 * math.pi / 4096.0
# Folded once: the per-step quantisation multiplies by exactly this double, as it always did.
ENCODER_STEPS_PER_RAD = 1.0 / ENCODER_RESOLUTION_RAD


def nothing() -> None:
    """Do nothing (the IMU update when no IMU row is read)."""


def read_only(a: np.ndarray) -> np.ndarray:
    """A read-only view of `a` (it still follows `a`'s in-place updates)."""
    v = a.view()
    v.flags.writeable = False
    return v


class ImuEuler:
    """ZYX Euler angles of the IMU quaternions, written in place into a fixed buffer.

    On Python floats and libm (`math.atan2`, `math.asin`), in the original order of
    operations. Not numpy's ufuncs: on a CPU with AVX-512, numpy's ``arctan2`` and
    ``arcsin`` dispatch to SIMD kernels that round differently from libm's in the last bit
    (on 8 % and 1 % of random arguments), and a walking robot turns the last bit into another
    trajectory. With libm, one seed gives the same bits on machines with and without AVX-512
    (RESULTS §23); on those without it, the same bits as numpy's ufuncs gave.

    Args:
        quat: Unit quaternions (w, x, y, z), shape (n, 4) (a view that is refreshed in place).
        out: Roll, pitch, yaw [rad], C-contiguous float64 of shape (n, 3), written by each call.
    """

    __slots__ = ("_quat", "_out", "_pack")

    def __init__(self, quat: np.ndarray, out: np.ndarray):
        n = quat.shape[0]
        if out.shape != (n, 3) or out.dtype != np.float64 or not out.flags.c_contiguous:
            raise ValueError("out must be a C-contiguous float64 array of shape (n, 3)")
        self._quat = quat
        self._out = out
        # One struct call writes every angle (cheaper than item assignment into the array).
        self._pack = struct.Struct(f"={3 * n}d").pack_into

    def __call__(self) -> None:
        """Recompute `out` from the current quaternions."""
        rpy: list[float] = []
        atan2, asin = math.atan2, math.asin
        for w, x, y, z in self._quat.tolist():
            # pitch = asin(2(wy - zx)), clipped as np.clip does (NaN passes through)
            a = (w * y - z * x) * 2.0
            rpy += (
                atan2((w * x + y * z) * 2.0, (x * x + y * y) * -2.0 + 1.0),  # roll
                asin(-1.0 if a < -1.0 else (1.0 if a > 1.0 else a)),
                atan2((w * z + x * y) * 2.0, (y * y + z * z) * -2.0 + 1.0),  # yaw
            )
        self._pack(self._out, 0, *rpy)  # type: ignore[arg-type]  # ndarray is a buffer
