"""The experiment registry: EXP-01..EXP-05, ANK-01..ANK-03, FINAL (thesis §6.4, §7) and ours.

An `Experiment` fixes everything about a trial except the genome and the seed: waist modes
and gains, ankle strategy, default fitness, trial length and count, and the ranges of the
seeded per-trial perturbations. Experiments are plain frozen data (JSON round-trip), so they
travel to worker processes and into `config.json`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from marta.control.ankle import AnkleConfig
from marta.control.balance import GAIN_BOUNDS, BalanceConfig
from marta.control.decoupled import ControllerConfig
from marta.control.tfs import LOWER, UPPER
from marta.control.waist import TABLE7_GAINS, WaistConfig
from marta.errors import MartaInputError
from marta.schemas import GAINS, read_json, validate
from marta.sim import ROBUST_PERTURBATION, PerturbationConfig, SimConfig

DATA_DIR = Path(__file__).resolve().parent / "data"
#: Q-learning-tuned waist gains shipped with the package (written by `marta tune`).
TUNED_GAINS_FILE = DATA_DIR / "tuned_gains.json"
#: FINAL's waist pitch gains (kp [rad/rad], ki [1/s], kd [s]): the Q-learning result in
#: `TUNED_GAINS_FILE`, written out here so that a registry name always means the same
#: controller (a test checks the two agree; re-tuning means updating both, on purpose).
FINAL_PITCH_GAINS: tuple[float, float, float] = (4.704355600983, 123.205906927837, 0.068805906431)

#: Mild trial-to-trial variation for the thesis arms (trials differ by seeded
#: initial joint noise, IMU noise and friction).
THESIS_PERTURBATION = PerturbationConfig(
    joint_noise_rad=0.01,
    friction_range=(0.9, 1.1),
    servo_gain_range=(1.0, 1.0),
    imu_noise_deg=0.2,
)

_ALL_PID = {"waist_yaw": "PID", "waist_roll": "PID", "waist_pitch": "PID"}

#: Gains a search may learn beside the nine TFS genes (a genome extension, `Experiment.learn`),
#: with their bounds: the walking-balance gains (`control.balance.GAIN_BOUNDS`) and the
#: waist pitch kp [rad/rad] (its ki, kd stay). The thesis tunes the waist on the standing
#: robot and asks, as future work, for a waist improved on the walking one: this is that.
LEARNABLE: dict[str, tuple[float, float]] = {**GAIN_BOUNDS, "waist_pitch_kp": (0.3, 6.0)}
#: Shorthands of `--learn`: ``balance`` (the eight feedback gains), ``floor`` (the floor
#: feed-forward's two), ``swing`` (the swing foot's clearance: lift and toe), ``terrain``
#: (the terrain adaptation's two), ``heading`` (the heading hold's gain), ``all``
#: (``balance`` and the waist pitch kp: what recipes learn; it meant exactly this before the
#: floor feed-forward, the swing clearance, the terrain adaptation and the heading hold
#: existed, and recipe.json files name it).
_EXTRA = ("floor_", "swing_", "terrain_", "heading_")
_FEEDBACK = tuple(g for g in GAIN_BOUNDS if not g.startswith(_EXTRA))
LEARN_GROUPS: dict[str, tuple[str, ...]] = {
    "balance": _FEEDBACK,
    "floor": tuple(g for g in GAIN_BOUNDS if g.startswith("floor_")),
    "swing": tuple(g for g in GAIN_BOUNDS if g.startswith("swing_")),
    "terrain": tuple(g for g in GAIN_BOUNDS if g.startswith("terrain_")),
    "heading": tuple(g for g in GAIN_BOUNDS if g.startswith("heading_")),
    "all": (*_FEEDBACK, "waist_pitch_kp"),
}


def parse_learn(names: str | Sequence[str] | None) -> tuple[str, ...]:
    """Learnable gain names from a list or a comma-separated string (groups expanded).

    Raises:
        MartaInputError: an unknown or repeated name (the allowed ones are listed).
    """
    if names is None:
        return ()
    items = [n.strip() for n in names.split(",")] if isinstance(names, str) else list(names)
    out: list[str] = []
    for n in items:
        if not isinstance(n, str) or not n:
            continue
        for m in LEARN_GROUPS.get(n, (n,)):
            if m not in LEARNABLE:
                raise MartaInputError(
                    f"learn: {m!r} is not learnable; allowed: "
                    f"{', '.join([*LEARN_GROUPS, *LEARNABLE])}"
                )
            if m in out:
                raise MartaInputError(f"learn: {m!r} is named twice")
            out.append(m)
    return tuple(out)


_SCENE_KINDS = ("flat", "slope", "bumps", "contact")
#: Push directions: name -> unit vector in the world frame (+x is forward, +y to the left).
PUSH_DIRECTIONS: dict[str, tuple[float, float, float]] = {
    "+x": (1.0, 0.0, 0.0),
    "-x": (-1.0, 0.0, 0.0),
    "+y": (0.0, 1.0, 0.0),
    "-y": (0.0, -1.0, 0.0),
}


def push_vector(force_n: float, direction: str) -> tuple[float, float, float]:
    """The force vector [N] of a push of `force_n` [N] in `direction` (`PUSH_DIRECTIONS`)."""
    u = PUSH_DIRECTIONS[direction]
    return (u[0] * force_n, u[1] * force_n, u[2] * force_n)


@dataclass(frozen=True)
class TrialCondition:
    """The floor and disturbances of one trial (for training under them).

    Attributes:
        scene: How to write the trial's scene with `marta.scenes`: ``{"kind": "slope",
            "degrees": 3, "direction": "up"}``, ``{"kind": "bumps", "height_mm": 5,
            "seed": 501}``, ``{"kind": "contact", "cone": "elliptic", "impratio": 10}`` or
            None for the shipped flat floor. Kept as arguments, not a file, so the
            condition travels to any worker and into config.json.
        latency_ms: Actuator latency [ms].
        push: A chest push ``{"force_n", "direction", "at_s", "duration_s"}`` or None.
    """

    scene: tuple[tuple[str, Any], ...] | None = None
    latency_ms: float = 0.0
    push: tuple[tuple[str, Any], ...] | None = None

    def __post_init__(self) -> None:
        if self.scene is not None:
            kind = dict(self.scene).get("kind")
            if kind not in _SCENE_KINDS:
                raise MartaInputError(
                    f"condition.scene.kind = {kind!r}; allowed: {', '.join(_SCENE_KINDS)}"
                )
        if not (isinstance(self.latency_ms, int | float) and 0.0 <= self.latency_ms <= 500.0):
            raise MartaInputError(f"condition.latency_ms = {self.latency_ms!r} is outside [0, 500]")
        if self.push is not None:
            p = dict(self.push)
            if p.get("direction") not in PUSH_DIRECTIONS or not isinstance(
                p.get("force_n"), int | float
            ):
                raise MartaInputError(
                    f"condition.push = {p!r} needs force_n and direction in "
                    f"{tuple(PUSH_DIRECTIONS)}"
                )

    @classmethod
    def make(
        cls,
        scene: dict[str, Any] | None = None,
        latency_ms: float = 0.0,
        push: dict[str, Any] | None = None,
    ) -> TrialCondition:
        """Build from plain dicts (the JSON form)."""
        return cls(
            None if scene is None else tuple(sorted(scene.items())),
            float(latency_ms),
            None if push is None else tuple(sorted(push.items())),
        )

    def scene_text(self) -> str | None:
        """The MJCF of the trial's scene (None: the shipped flat floor)."""
        if self.scene is None:
            return None
        from marta import scenes

        kw = dict(self.scene)
        kind = kw.pop("kind")
        makers: dict[str, Callable[..., str]] = {
            "flat": scenes.flat, "slope": scenes.slope, "bumps": scenes.bumps,
            "contact": scenes.contact,
        }  # fmt: skip
        try:
            return makers[kind](**kw)
        except TypeError as e:
            raise MartaInputError(f"condition.scene {dict(self.scene)}: {e}") from None

    def push_tuple(self) -> tuple[float, tuple[float, float, float], float] | None:
        """(start [s], force [N], duration [s]) as `rollout.run_trial` takes it."""
        if self.push is None:
            return None
        p = dict(self.push)
        vec = push_vector(float(p["force_n"]), p["direction"])
        return (float(p.get("at_s", 8.0)), vec, float(p.get("duration_s", 0.1)))

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return {
            "scene": None if self.scene is None else dict(self.scene),
            "latency_ms": self.latency_ms,
            "push": None if self.push is None else dict(self.push),
        }


@dataclass(frozen=True)
class Experiment:
    """One experimental arm.

    Attributes:
        name: Registry key, e.g. "EXP-05".
        description: One line for `marta experiments`.
        controller: Waist, ankle and ramp settings.
        fitness: Default fitness name (FF1..FF6).
        seconds: Default trial length [s].
        trials: Default trials per genome.
        perturbation: Ranges of the per-trial perturbations.
        thesis: Where the thesis describes it.
        conditions: Floors and disturbances the trials cycle through (trial i of a genome
            walks ``conditions[i % len(conditions)]``); empty: the flat floor throughout.
        learn: Gains (`LEARNABLE` names) a search learns beside the TFS genome: its search
            vector is the nine genes, then these, in this order (`split`, `extend`). The
            values in `controller` are where a search starts and what a replay uses.
        toe: The toe joints' mode (`marta.sim.TOE_MODES`: driven, compliant, free).
    """

    name: str
    description: str
    controller: ControllerConfig
    fitness: str = "FF4"
    seconds: float = 35.0
    trials: int = 3
    perturbation: PerturbationConfig = field(default_factory=lambda: THESIS_PERTURBATION)
    thesis: str = ""
    conditions: tuple[TrialCondition, ...] = ()
    learn: tuple[str, ...] = ()
    toe: str = "driven"

    def __post_init__(self) -> None:
        object.__setattr__(self, "learn", parse_learn(tuple(self.learn)))
        SimConfig(toe=self.toe)  # checks the mode

    # ------------------------------------------------------------ genome extension
    def learned_values(self) -> dict[str, float]:
        """The current value of each `learn` gain."""
        b = self.controller.balance
        kp = self.controller.waist.gain("waist_pitch")[0]
        return {n: float(kp if n == "waist_pitch_kp" else getattr(b, n)) for n in self.learn}

    def with_learned(self, values: Mapping[str, float]) -> Experiment:
        """A copy with some learnable gains set (`LEARNABLE` names; `learn` unchanged)."""
        values = dict(values)
        exp = self
        kp = values.pop("waist_pitch_kp", None)
        if kp is not None:
            _, ki, kd = self.controller.waist.gain("waist_pitch")
            exp = exp.with_gains({"waist_pitch": (float(kp), ki, kd)})
        if values:
            parse_learn(tuple(values))
            bal = replace(exp.controller.balance, **{k: float(v) for k, v in values.items()})
            exp = replace(exp, controller=replace(exp.controller, balance=bal))
        return exp

    def search_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds of the search vector: Table 6's, then `learn`'s."""
        lo = [LEARNABLE[n][0] for n in self.learn]
        hi = [LEARNABLE[n][1] for n in self.learn]
        return np.concatenate([LOWER, lo]), np.concatenate([UPPER, hi])

    def split(self, x: Sequence[float] | np.ndarray) -> tuple[np.ndarray, Experiment]:
        """The TFS genome and the experiment a search vector stands for.

        Raises:
            ValueError: `x` is not 9 + len(learn) long.
        """
        x = np.asarray(x, dtype=np.float64)
        n = len(LOWER)
        if x.shape != (n + len(self.learn),):
            raise ValueError(f"search vector of length {x.size}, expected {n + len(self.learn)}")
        if not self.learn:
            return x, self
        return x[:n], self.with_learned(dict(zip(self.learn, x[n:].tolist(), strict=True)))

    def extend(self, genome: Sequence[float] | np.ndarray) -> np.ndarray:
        """The search vector of a TFS genome with this experiment's current learnable gains.

        The gains are clipped into `LEARNABLE`'s bounds.
        """
        vals = [min(max(v, LEARNABLE[k][0]), LEARNABLE[k][1])
                for k, v in self.learned_values().items()]  # fmt: skip
        return np.concatenate([np.asarray(genome, dtype=np.float64), vals])

    def condition(self, trial: int) -> TrialCondition | None:
        """The condition of trial `trial` of a genome (None: the flat floor)."""
        return self.conditions[trial % len(self.conditions)] if self.conditions else None

    def sim_config(self, latency_s: float = 0.0) -> SimConfig:
        """Simulator settings of this experiment (with an actuator latency [s])."""
        return SimConfig(perturbation=self.perturbation, latency_s=latency_s, toe=self.toe)

    def with_gains(self, gains: dict[str, tuple[float, float, float]]) -> Experiment:
        """A copy with some waist gains replaced (modes unchanged)."""
        w = self.controller.waist
        new = WaistConfig.make(dict(w.modes), {**dict(w.gains), **gains})
        return replace(self, controller=replace(self.controller, waist=new))

    def to_dict(self) -> dict:
        """JSON-able form (the inverse of `experiment_from_dict`)."""
        d = {
            "name": self.name,
            "description": self.description,
            "controller": self.controller.to_dict(),
            "fitness": self.fitness,
            "seconds": self.seconds,
            "trials": self.trials,
            "perturbation": self.perturbation.to_dict(),
            "thesis": self.thesis,
        }
        if self.conditions:  # only when set, so older experiments keep their hash
            d["conditions"] = [c.to_dict() for c in self.conditions]
        if self.learn:  # likewise
            d["learn"] = list(self.learn)
        if self.toe != "driven":  # likewise
            d["toe"] = self.toe
        return d


def experiment_from_dict(d: Mapping[str, Any]) -> Experiment:
    """Rebuild an `Experiment` from `Experiment.to_dict` output."""
    c = d["controller"]
    waist = WaistConfig.make(
        c["waist"]["modes"], {k: tuple(v) for k, v in c["waist"]["gains"].items()}
    )
    ctrl = ControllerConfig(
        waist=waist,
        ankle=AnkleConfig(**c["ankle"]),
        ramp_cycles=int(c["ramp_cycles"]),
        posture_blend_s=float(c["posture_blend_s"]),
        balance=BalanceConfig(**c.get("balance", {})),
    )
    return Experiment(
        name=d["name"],
        description=d["description"],
        controller=ctrl,
        fitness=d["fitness"],
        seconds=float(d["seconds"]),
        trials=int(d["trials"]),
        perturbation=PerturbationConfig.from_dict(d["perturbation"]),
        thesis=d.get("thesis", ""),
        conditions=tuple(TrialCondition.make(**c) for c in d.get("conditions", [])),
        learn=parse_learn(d.get("learn") or ()),
        toe=d.get("toe", "driven"),
    )


def _arm(
    name: str,
    description: str,
    modes: dict[str, str],
    ankle: str = "ANK-01",
    thesis: str = "",
    ramp_cycles: int = 4,
    **kw,
) -> Experiment:
    ctrl = ControllerConfig(
        waist=WaistConfig.make(modes), ankle=AnkleConfig(strategy=ankle), ramp_cycles=ramp_cycles
    )
    return Experiment(name=name, description=description, controller=ctrl, thesis=thesis, **kw)


def load_gains_file(path: str | Path) -> dict[str, tuple[float, float, float]]:
    """Read waist gains written by `marta tune` or by hand (`schemas.GAINS`).

    Accepted forms: ``{"joint": "waist_pitch", "kp": .., "ki": .., "kd": ..}`` (one joint, as
    `marta tune --json` prints) or ``{"gains": {"waist_pitch": [kp, ki, kd], ...}}``; every
    gain a number in [0, 1e4): kp [rad/rad], ki [1/s], kd [s].

    Raises:
        MartaInputError: unreadable file, bad JSON, unknown joint, or a gain that is not a
            number in range (one line naming the file and the field).
    """
    p = Path(path)
    d = read_json(p, "gains file")
    validate(d, GAINS, f"gains file {p}")
    if "gains" in d:
        raw = d["gains"]
    else:
        raw = {d["joint"]: [d["kp"], d["ki"], d["kd"]]}
    out: dict[str, tuple[float, float, float]] = {}
    for joint, (kp, ki, kd) in raw.items():
        out[joint] = (float(kp), float(ki), float(kd))
    return out


#: ROBUST-B's walking-balance gains and waist pitch kp [rad/rad]: the search of
#: scripts/tune_balance.py on the shipped genome (data/balance_gait.json records the commands).
ROBUST_B_BALANCE = BalanceConfig(
    kp_pitch=-1.0011908596552506,
    kd_pitch=-0.04315451888876953,
    ki_pitch=-0.3314741540834474,
    kp_roll=1.4590990500039798,
    kd_roll=0.08490349138200404,
    ki_roll=0.2743286509257601,
    step_pitch=0.25961269774213314,
    step_roll=-0.44386599759661305,
)
ROBUST_B_WAIST_PITCH_KP = 3.7563849093355737


def _robust_b() -> Experiment:
    base = _arm(
        "ROBUST-B",
        "ours: ROBUST's gait and randomisation with the walking-balance feedback (pelvis-IMU "
        "ankle P/D/I by pad load, swing-hip stepping) and its tuned waist pitch kp",
        _ALL_PID,
        fitness="FF5",
        perturbation=ROBUST_PERTURBATION,
        thesis="beyond the thesis (its future work: ankle strategies while walking)",
        ramp_cycles=8,
    )
    _, ki, kd = TABLE7_GAINS["waist_pitch"]
    base = base.with_gains({"waist_pitch": (ROBUST_B_WAIST_PITCH_KP, ki, kd)})
    return replace(base, controller=replace(base.controller, balance=ROBUST_B_BALANCE))


#: The floors and disturbances ROBUST-D's trials cycle through: the issue's bar, with a
#: training bump layout (seed 501) that the robustness suite (layouts 1000+) never walks.
DISTURBANCE_CONDITIONS: tuple[TrialCondition, ...] = (
    TrialCondition.make(),
    *(TrialCondition.make({"kind": "slope", "degrees": 3.0, "direction": d})
      for d in ("up", "down", "left", "right")),
    TrialCondition.make({"kind": "bumps", "height_mm": 5.0, "seed": 501}),
    *(TrialCondition.make(push={"force_n": 10.0, "direction": d, "at_s": 8.0,
                                "duration_s": 0.1})
      for d in ("+x", "-x", "+y", "-y")),
    TrialCondition.make(latency_ms=20.0),
)  # fmt: skip


#: ROBUST-L's trials: the flat floor with and without 20 ms of latency, then every other
#: disturbance of `DISTURBANCE_CONDITIONS` *with* 20 ms of latency (a real servo bus always
#: has some; under ROBUST-D one trial in 11 had it, and its genomes lost that margin).
LATENCY_CONDITIONS: tuple[TrialCondition, ...] = (
    DISTURBANCE_CONDITIONS[0],
    *(replace(c, latency_ms=20.0) for c in DISTURBANCE_CONDITIONS[:-1]),
)


def _with_conditions(
    base: Experiment, name: str, description: str, conditions: tuple[TrialCondition, ...]
) -> Experiment:
    """`base` with other trial conditions, one trial per condition."""
    return replace(
        base,
        name=name,
        description=description,
        conditions=conditions,
        trials=len(conditions),
    )


def _robust_l() -> Experiment:
    return _with_conditions(
        _robust_d(),
        "ROBUST-L",
        "ours: ROBUST-D with 20 ms of actuator latency in every disturbed trial "
        "(and one flat trial without)",
        LATENCY_CONDITIONS,
    )


#: ROBUST-M's trials: every `DISTURBANCE_CONDITIONS` condition once, then 20 ms of latency
#: added to the uphill slope, a second bump layout and the two sideways pushes, the cells
#: where latency cost gaits most (RESULTS §13). Under ROBUST-L (latency in every disturbed
#: trial) gaits slowed and lost bumps; under ROBUST-D (latency once) they lost latency.
MIXED_CONDITIONS: tuple[TrialCondition, ...] = (
    *DISTURBANCE_CONDITIONS,
    replace(DISTURBANCE_CONDITIONS[1], latency_ms=20.0),
    TrialCondition.make({"kind": "bumps", "height_mm": 5.0, "seed": 502}, latency_ms=20.0),
    replace(DISTURBANCE_CONDITIONS[8], latency_ms=20.0),
    replace(DISTURBANCE_CONDITIONS[9], latency_ms=20.0),
)


def _robust_m() -> Experiment:
    return _with_conditions(
        _robust_d(),
        "ROBUST-M",
        "ours: ROBUST-D's 11 trials plus 20 ms of latency on an uphill slope, a second bump "
        "layout and the sideways pushes (15 trials)",
        MIXED_CONDITIONS,
    )


#: ROBUST-N's starting swing clearance [rad] and floor feed-forward [rad/rad, s]. The lift
#: was measured by hand off the bar (trial seed 4242, bump layout 501): on a ROBUST-D gait
#: 0.07 took 5 mm bumps from 1/6 to 4/6 and the flat 35 s from 6.9 m to 8.3 m (RESULTS §14);
#: the floor gain starts half-way to the −0.6 chosen for robust-m (RESULTS §13). Its filter's
#: tau is 5 s, not 2: once the foot IMUs were read live, 2 s let bump edges and toe-off
#: wobble the estimate (±1.4° on a 3° slope) and the shipped gait fell downhill; off the bar
#: (seed 4646) tau 2 / 5 / 10 s lost 4 / 2 / 3 of 120 trials (RESULTS §17).
ROBUST_N_SWING_LIFT = 0.07
ROBUST_N_FLOOR = (-0.3, 5.0)


def _robust_n() -> Experiment:
    base = replace(
        _robust_m(),
        name="ROBUST-N",
        description="ours: ROBUST-M's 15 trials with the swing foot's clearance and the floor "
        "feed-forward switched on (the starting values a search refines)",
    )
    bal = replace(
        base.controller.balance,
        swing_lift=ROBUST_N_SWING_LIFT,
        floor_pitch=ROBUST_N_FLOOR[0],
        floor_tau_s=ROBUST_N_FLOOR[1],
    )
    return replace(base, controller=replace(base.controller, balance=bal))


#: ROBUST-O's trials: ROBUST-N's 15 and three more 5 mm bump layouts (503-505; the last with
#: 20 ms of latency). Bumps were the item every recipe pick failed on the bar (RESULTS §14,
#: §15), and off the bar the shipped gait stayed up on layout 601 in only 6 of 8 trials
#: against 9 of 10 on the bar's (RESULTS §16): with two layouts a genome can learn the
#: layouts, not bumps.
#: Pushes, which every tune pick passed, keep their four trials.
VARIED_BUMP_CONDITIONS: tuple[TrialCondition, ...] = (
    *MIXED_CONDITIONS,
    TrialCondition.make({"kind": "bumps", "height_mm": 5.0, "seed": 503}),
    TrialCondition.make({"kind": "bumps", "height_mm": 5.0, "seed": 504}),
    TrialCondition.make({"kind": "bumps", "height_mm": 5.0, "seed": 505}, latency_ms=20.0),
)


def _robust_o() -> Experiment:
    return _with_conditions(
        _robust_n(),
        "ROBUST-O",
        "ours: ROBUST-N's 15 trials plus three more 5 mm bump layouts, one with "
        "20 ms of latency (18 trials)",
        VARIED_BUMP_CONDITIONS,
    )


#: ROBUST-V's trials: ROBUST-O's 18 and 3 deg downhill twice more, once with 20 ms of
#: latency. Downhill was one trial in 18 under ROBUST-O, and it is the item the last pick of
#: both seeds run through the whole recipe failed on the bar (seed 1: 30 %, seed 2: 80 %;
#: every other item of seed 2's passed; RESULTS §18-§19). Measured in recipe robust's
#: stages 3-5 and not kept there: seed 2's picks then stood 100 % on every slope but lost
#: bumps, latency and speed, and no pick of seeds 1 or 2 passed more bar items (RESULTS §19).
DOWNHILL_CONDITIONS: tuple[TrialCondition, ...] = (
    *VARIED_BUMP_CONDITIONS,
    DISTURBANCE_CONDITIONS[2],
    replace(DISTURBANCE_CONDITIONS[2], latency_ms=20.0),
)


def _robust_v() -> Experiment:
    return _with_conditions(
        _robust_n(),
        "ROBUST-V",
        "ours: ROBUST-O's 18 trials plus 3 deg downhill twice more, once with 20 ms of "
        "latency (20 trials)",
        DOWNHILL_CONDITIONS,
    )


#: ROBUST-U's trials ("uneven"): the flat floor and three 5 mm bump layouts (501, 503,
#: 504). The walk stage is where a random start's genome moves most, and a gait's bump
#: survival belongs to its genome, not to its gains: swapping gains between the shipped gait
#: and a recipe pick left each genome's bump survival as it was, and every stage after walk
#: refines the walk pick only locally (RESULTS §17). Trained on the flat floor alone, seeds 1
#: and 2's walk picks stood 0 % on the bar's bumps; under ROBUST-U, three seeds' stood 60-90 %
#: (RESULTS §18).
WALK_BUMP_CONDITIONS: tuple[TrialCondition, ...] = (
    TrialCondition.make(),
    *(TrialCondition.make({"kind": "bumps", "height_mm": 5.0, "seed": s}) for s in (501, 503, 504)),
)


def _robust_u() -> Experiment:
    return _with_conditions(
        _robust_b(),
        "ROBUST-U",
        "ours: ROBUST-B walked on the flat floor and three 5 mm bump layouts "
        "(4 trials): the recipe's walk stage, which chooses the genome's basin",
        WALK_BUMP_CONDITIONS,
    )


def _robust_d() -> Experiment:
    b = _robust_b()
    return replace(
        b,
        name="ROBUST-D",
        description="ours: ROBUST-B trained under disturbances: each genome's trials walk "
        "3 deg slopes, 5 mm bumps, 10 N pushes, 20 ms latency and the flat floor",
        conditions=DISTURBANCE_CONDITIONS,
        trials=len(DISTURBANCE_CONDITIONS),
        seconds=20.0,
    )


def _final() -> Experiment:
    base = _arm(
        "FINAL",
        "EXP-05 with the Q-learning-tuned waist pitch gains (thesis §7.3)",
        _ALL_PID,
        thesis="§7.3",
    )
    return base.with_gains({"waist_pitch": FINAL_PITCH_GAINS})


_REGISTERED: tuple[Experiment, ...] = (
    _arm("EXP-01", "waist fixed (rigid trunk)", {}, thesis="§6.4 EXP-01"),
    _arm(
        "EXP-02",
        "waist pitch P, roll and yaw fixed",
        {"waist_pitch": "P"},
        thesis="§6.4 EXP-02",
    ),
    _arm(
        "EXP-03",
        "waist pitch + yaw PID, roll fixed",
        {"waist_pitch": "PID", "waist_yaw": "PID"},
        thesis="§6.4 EXP-03",
    ),
    _arm(
        "EXP-04",
        "waist pitch + roll PID, yaw fixed",
        {"waist_pitch": "PID", "waist_roll": "PID"},
        thesis="§6.4 EXP-04",
    ),
    _arm("EXP-05", "waist pitch + roll + yaw PID", _ALL_PID, thesis="§6.4 EXP-05"),
    _arm(
        "ANK-01",
        "EXP-05 waist, ankles from eq. 105-106, 108-109",
        _ALL_PID,
        "ANK-01",
        thesis="§6.4.5 ANK-01",
    ),
    _arm(
        "ANK-02",
        "EXP-05 waist, ankles levelled by the foot IMUs",
        _ALL_PID,
        "ANK-02",
        thesis="§6.4.5 ANK-02",
    ),
    _arm(
        "ANK-03",
        "EXP-05 waist, foot IMUs + pelvis IMU beyond MaxIncl (eq. 107)",
        _ALL_PID,
        "ANK-03",
        thesis="§6.4.5 ANK-03",
    ),
    _final(),
    _arm(
        "ROBUST",
        "ours: EXP-05, 8-cycle damping ramp, FF5 under servo/friction/joint/IMU randomisation",
        _ALL_PID,
        fitness="FF5",
        perturbation=ROBUST_PERTURBATION,
        thesis="beyond the thesis",
        # The one gait extension it needs: at T ~ 0.55 s the thesis's 4-cycle ramp ends
        # after 2.2 s and 2/10 randomised trials fell right there; 8 cycles: 10/10.
        ramp_cycles=8,
    ),
    _arm(
        "ROBUST-S",
        "ours: ROBUST with each genome's trials spread over the friction x servo-gain box "
        "(Latin hypercube)",
        _ALL_PID,
        fitness="FF5",
        perturbation=replace(ROBUST_PERTURBATION, stratified=True),
        thesis="beyond the thesis",
        ramp_cycles=8,
    ),
    _arm(
        "ROBUST-W",
        "ours: ROBUST-S over a wider box: friction x0.5-1.5, servo stiffness x0.7-1.35",
        _ALL_PID,
        fitness="FF5",
        perturbation=replace(
            ROBUST_PERTURBATION,
            friction_range=(0.5, 1.5),
            servo_gain_range=(0.7, 1.35),
            stratified=True,
        ),
        thesis="beyond the thesis",
        ramp_cycles=8,
    ),
    _robust_b(),
    _robust_d(),
    _robust_l(),
    _robust_m(),
    _robust_n(),
    _robust_o(),
    _robust_u(),
    _robust_v(),
)


def by_name(experiments: Sequence[Experiment]) -> dict[str, Experiment]:
    """The experiments keyed by name.

    Raises:
        ValueError: a name taken twice (a dict built directly would keep the last one and
            silently drop the first).
    """
    out = {e.name: e for e in experiments}
    if len(out) != len(experiments):
        names = [e.name for e in experiments]
        dups = sorted({n for n in names if names.count(n) > 1})
        raise ValueError(f"experiment names registered twice: {', '.join(dups)}")
    return out


#: The experiments by name.
EXPERIMENTS: dict[str, Experiment] = by_name(_REGISTERED)


def get_experiment(name: str) -> Experiment:
    """Look an experiment up by name.

    Raises:
        MartaInputError: unknown name (the message lists the registry).
    """
    try:
        return EXPERIMENTS[name]
    except KeyError:
        raise MartaInputError(
            f"experiment {name!r} is not registered; choose one of {', '.join(EXPERIMENTS)}"
        ) from None
