"""Domain randomization: the seeded per-trial perturbations of friction, servos and noise.

`PerturbationConfig` holds the ranges (part of an experiment), `draw` turns a trial's
generator into the values of one trial (`Perturbation`); the simulator applies them.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from marta.errors import MartaInputError


def check_range(name: str, value: float, lo: float, hi: float) -> None:
    """Raise `MartaInputError` naming `name` unless lo <= value <= hi (and finite)."""
    if not (isinstance(value, int | float) and math.isfinite(value) and lo <= value <= hi):
        raise MartaInputError(f"{name} = {value!r} is outside [{lo:g}, {hi:g}]")


@dataclass(frozen=True)
class PerturbationConfig:
    """Ranges of the seeded per-trial perturbations (each may be zero).

    Attributes:
        joint_noise_rad: Std. dev. of Gaussian noise added to every joint's initial angle [rad].
        friction_range: Uniform range of the scale applied to every geom's sliding friction.
        servo_gain_range: Uniform range of the scale applied to every servo's stiffness kp.
        imu_noise_deg: Std. dev. of white noise on each IMU angle reading [deg].
        stratified: Spread a genome's trials over the friction and servo-gain ranges (a Latin
            hypercube: with n trials each range is cut into n equal strata, and every stratum
            of each gets exactly one trial) instead of drawing them independently, so that
            every genome meets the corners of the box. Needs the trial's place among its
            genome's trials (see `Stratum`); without it a trial is drawn independently.
    """

    joint_noise_rad: float = 0.0
    friction_range: tuple[float, float] = (1.0, 1.0)
    servo_gain_range: tuple[float, float] = (1.0, 1.0)
    imu_noise_deg: float = 0.0
    stratified: bool = False

    def __post_init__(self) -> None:
        check_range("perturbation.joint_noise_rad", self.joint_noise_rad, 0.0, 0.5)
        check_range("perturbation.imu_noise_deg", self.imu_noise_deg, 0.0, 20.0)
        if not isinstance(self.stratified, bool):
            raise MartaInputError(
                f"perturbation.stratified = {self.stratified!r} must be true or false"
            )
        for name, (lo, hi), (amin, amax) in (
            ("perturbation.friction_range", self.friction_range, (0.05, 5.0)),
            ("perturbation.servo_gain_range", self.servo_gain_range, (0.1, 5.0)),
        ):
            check_range(name + "[0]", lo, amin, amax)
            check_range(name + "[1]", hi, lo, amax)

    def to_dict(self) -> dict:
        """JSON-able form (tuples become lists).

        ``stratified`` appears only when on, so the configs (and config hashes) of runs made
        before it existed are unchanged.
        """
        d = {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}
        if not self.stratified:
            del d["stratified"]
        return d

    @classmethod
    def from_dict(cls, d: dict) -> PerturbationConfig:
        """Inverse of `to_dict`; unknown keys are an error."""
        known = set(cls.__dataclass_fields__)
        bad = set(d) - known
        if bad:
            raise MartaInputError(
                f"perturbation: unknown key(s) {sorted(bad)}; allowed: {sorted(known)}"
            )
        kw: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}
        return cls(**kw)


#: The training-time randomisation of the robust gait (issue "robust shipped gait").
ROBUST_PERTURBATION = PerturbationConfig(
    joint_noise_rad=0.02,
    friction_range=(0.7, 1.3),
    servo_gain_range=(0.85, 1.15),
    imu_noise_deg=0.5,
)


@dataclass(frozen=True)
class Stratum:
    """A trial's place among its genome's trials, for stratified perturbations.

    Attributes:
        index: The trial's index, 0 <= index < count.
        count: Number of trials of the genome.
        seed: Seed shared by all the genome's trials: it draws the permutation that pairs
            friction strata with servo-gain strata.
    """

    index: int
    count: int
    seed: int

    def __post_init__(self) -> None:
        if not (0 <= self.index < self.count):
            raise MartaInputError(f"stratum index {self.index} is outside [0, {self.count})")

    def strata(self) -> tuple[int, int]:
        """(friction stratum, servo-gain stratum) of this trial."""
        perm = np.random.default_rng(self.seed).permutation(self.count)
        return self.index, int(perm[self.index])


@dataclass(frozen=True)
class Perturbation:
    """The perturbation values drawn for one trial.

    Attributes:
        joint_noise_rad: Std. dev. of the initial joint noise used [rad].
        friction_scale: Friction scale drawn for this trial [-].
        servo_gain_scale: Servo stiffness scale drawn for this trial [-].
        imu_noise_deg: Std. dev. of the IMU angle noise used [deg].
    """

    joint_noise_rad: float = 0.0
    friction_scale: float = 1.0
    servo_gain_scale: float = 1.0
    imu_noise_deg: float = 0.0

    def to_dict(self) -> dict[str, float]:
        """JSON-able form (the `perturbation` object of `marta walk --json`)."""
        return asdict(self)


def draw(
    pc: PerturbationConfig, rng: np.random.Generator, dof: int, stratum: Stratum | None = None
) -> tuple[Perturbation, np.ndarray]:
    """Draw one trial's perturbation values from its generator.

    The draw order is fixed (friction, servo gain, joint noise) and every draw is made even
    when its range is zero, so a trial's stream of random numbers does not depend on which
    perturbations are switched on.

    Args:
        pc: The ranges.
        rng: The trial's generator (advanced by exactly 2 + `dof` draws).
        dof: Number of joints that get initial noise.
        stratum: The trial's place among its genome's trials; with ``pc.stratified`` its
            friction and servo gain are drawn inside its strata (the same number of draws).

    Returns:
        The drawn values, and the initial joint-angle noise [rad], shape (dof,).
    """
    if pc.stratified and stratum is not None:
        # Two standard uniforms, as the independent draws below consume, placed inside the
        # trial's strata: (k + U) / n of each range.
        (lo_f, hi_f), (lo_g, hi_g) = pc.friction_range, pc.servo_gain_range
        kf, kg = stratum.strata()
        n = stratum.count
        friction = lo_f + (hi_f - lo_f) * (kf + float(rng.random())) / n
        gain = lo_g + (hi_g - lo_g) * (kg + float(rng.random())) / n
    else:
        friction = float(rng.uniform(*pc.friction_range))
        gain = float(rng.uniform(*pc.servo_gain_range))
    noise = rng.normal(0.0, 1.0, dof) * pc.joint_noise_rad
    return Perturbation(pc.joint_noise_rad, friction, gain, pc.imu_noise_deg), noise
