"""The sensor model: encoder quantisation and IMU Euler angles, computed in place.

Numpy only; the `Simulator` owns the buffers and calls these every control step.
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

    Products and sums are done on Python floats (cheaper than numpy calls on 4-element
    arrays), in the original order, so they give the same bits. The transcendental functions
    stay numpy ufuncs: their SIMD kernels round differently from libm's in the last bit, and
    results must stay bit-identical to every committed run (docs/RESULTS.md, hot path).
    ``arctan2`` writes the whole contiguous (n, 3) output; its pitch column gets
    atan2(0, 1) = 0, which ``arcsin`` then overwrites.

    Args:
        quat: Unit quaternions (w, x, y, z), shape (n, 4) (a view that is refreshed in place).
        out: Roll, pitch, yaw [rad], C-contiguous float64 of shape (n, 3), written by each call.
    """

    __slots__ = ("_quat", "_buf", "_num", "_den", "_sin", "_out", "_out_pitch", "_pack")

    def __init__(self, quat: np.ndarray, out: np.ndarray):
        n = quat.shape[0]
        if out.shape != (n, 3) or out.dtype != np.float64 or not out.flags.c_contiguous:
            raise ValueError("out must be a C-contiguous float64 array of shape (n, 3)")
        self._quat = quat
        # [atan2 numerators (n, 3) | denominators (n, 3) | asin arguments (n)], packed by one
        # struct call (cheaper than converting a Python list into the array).
        self._buf = np.zeros(7 * n)
        self._num = self._buf[: 3 * n].reshape(n, 3)
        self._den = self._buf[3 * n : 6 * n].reshape(n, 3)
        self._sin = self._buf[6 * n :]
        self._out = out
        self._out_pitch = out[:, 1]
        self._pack = struct.Struct(f"={7 * n}d").pack_into

    def __call__(self) -> None:
        """Recompute `out` from the current quaternions."""
        num: list[float] = []
        den: list[float] = []
        sin: list[float] = []
        for w, x, y, z in self._quat.tolist():
            # roll = atan2(2(wx + yz), 1 - 2(x² + y²)); yaw = atan2(2(wz + xy), 1 - 2(y² + z²))
            num += ((w * x + y * z) * 2.0, 0.0, (w * z + x * y) * 2.0)
            den += ((x * x + y * y) * -2.0 + 1.0, 1.0, (y * y + z * z) * -2.0 + 1.0)
            # pitch = asin(2(wy - zx)), clipped as np.clip does (NaN passes through)
            a = (w * y - z * x) * 2.0
            sin.append(-1.0 if a < -1.0 else (1.0 if a > 1.0 else a))
        self._pack(self._buf, 0, *num, *den, *sin)  # type: ignore[arg-type]  # ndarray is a buffer
        np.arctan2(self._num, self._den, out=self._out)
        np.arcsin(self._sin, out=self._out_pitch)
