"""A standard, seeded robustness suite: survival against magnitude, per factor, for any gait.

`SUITE` is the suite as data: one frozen `Factor` per disturbance (chest pushes, slopes,
random bumps, actuator latency, contact models, a long walk), each with its unit, its
magnitudes and the lines of its plot (directions or variants). `run_suite` walks a gait
(`marta.walk`) through every cell (factor, variant, push phase, magnitude) and writes into
its output folder:

* ``robustness.json``: every cell's survival fraction, trials up, mean dx and time up, its
  per-trial figures and the ``marta walk`` command line that reproduces it;
* ``<factor>.png``: survival [0-1] against magnitude, one line per direction or variant;
* ``robustness.html``: a static page (no scripts) with a table per factor and the plots;
* ``scenes/*.xml``: the generated scene files the cells walked on.

Seeds. Every cell walks the same trial seeds, ``marta.walk(seed=SEED)`` with the suite's
seed (default `DEFAULT_SEED`, never a seed the shipped gait was trained or selected with):
common random numbers, so that a change of survival between two magnitudes is the factor's
and not a different draw of the experiment's own randomisation (servo, friction, joint and
IMU noise), which stays on in every trial. A cell therefore depends only on the suite's
seed and the cell, never on the worker that ran it, and each one is reproduced by its
recorded command. Bump layouts use `BUMP_LAYOUT_SEED` (training never walks on bumps).

Pushes are 0.1 s long, on the chest, at three gait phases (``8 s + k T / 3`` with T the
gait's period); the largest impulse survived per direction is then found by bisection over
the force, the phases pooled (survival >= `SURVIVAL_BAR` of all their trials).
"""

from __future__ import annotations

import os
import re
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from marta.atomic import atomic_write_json, atomic_write_text
from marta.config import check_seed
from marta.errors import MartaInputError
from marta.gait import Gait

__all__ = [
    "ACCEPTANCE",
    "BarResult",
    "check_bar",
    "DEFAULT_SEED",
    "SUITE",
    "Acceptance",
    "Factor",
    "SuiteResult",
    "run_suite",
]

#: Format of ``robustness.json``.
FORMAT = "marta-robustness/1"
#: Seed of every cell's trials when none is given: never one the shipped gait saw.
DEFAULT_SEED = 7001
#: Trials per cell and trial length [s] of the full suite (the issue's acceptance test).
DEFAULT_TRIALS, DEFAULT_SECONDS = 10, 20.0
#: The same for ``quick=True`` (what CI runs).
QUICK_TRIALS, QUICK_SECONDS = 2, 4.0
#: A cell "survives" when at least this fraction of its trials stays up.
SURVIVAL_BAR = 0.9
#: First push of the full suite [s]: well after the 8-cycle damping ramp (~4.4 s).
PUSH_AT_S = 8.0
#: Push duration [s].
PUSH_DURATION_S = 0.1
#: Push phases, as fractions of the gait's period after `PUSH_AT_S`.
PUSH_PHASES = (0.0, 1.0 / 3.0, 2.0 / 3.0)
#: Bisection steps over the push force (full suite; quick: 1).
BISECTION_STEPS = 4
#: Seed of the bump layouts: documented range 1000+, disjoint from every training seed.
BUMP_LAYOUT_SEED = 1000
#: Length of the long walk [s] (quick: twice the quick trial length).
LONG_WALK_S = 120.0

Magnitude = float | str


@dataclass(frozen=True)
class Trial:
    """What one cell changes against the shipped flat floor (a `marta.walk` condition).

    Attributes:
        scene: Scene name under ``scenes/`` and the function writing its MJCF text, or None
            for the shipped floor.
        latency_ms: Actuator latency [ms].
        push: (force [N], direction, start [s], duration [s]), or None.
        seconds: Trial length [s], or None for the suite's.
    """

    scene: tuple[str, Callable[[], str]] | None = None
    latency_ms: float = 0.0
    push: tuple[float, str, float, float] | None = None
    seconds: float | None = None


@dataclass(frozen=True)
class Context:
    """What a factor needs to build a cell: the gait's period and the suite's settings.

    Attributes:
        period_s: The gait's period T [s] (``gait.genome[0]``).
        seconds: Trial length [s].
        quick: Whether this is the quick suite.
        bump_layout: Seed of the bumps' layout (the suite's and the bar's:
            `BUMP_LAYOUT_SEED`).
    """

    period_s: float
    seconds: float
    quick: bool
    bump_layout: int = BUMP_LAYOUT_SEED

    @property
    def push_at_s(self) -> float:
        """Start of the phase-0 push [s]; the quick suite's short trials push half-way."""
        return self.seconds / 2.0 if self.quick else PUSH_AT_S


@dataclass(frozen=True)
class Factor:
    """One disturbance of the suite.

    Attributes:
        name: Its name (``--factors``).
        unit: Unit of the magnitudes ("" for named variants).
        magnitudes: Magnitudes of the full suite, mildest first (numbers or variant labels).
        quick: Magnitudes of the quick suite.
        variants: The lines of its plot (push/slope directions; one line otherwise).
        build: (variant, magnitude, phase, context) -> the cell's `Trial`.
        description: One line for the report.
        phases: Push phases (fractions of the period); (0.0,) when it has none.
    """

    name: str
    unit: str
    magnitudes: tuple[Magnitude, ...]
    quick: tuple[Magnitude, ...]
    variants: tuple[str, ...]
    build: Callable[[str, Magnitude, float, Context], Trial]
    description: str
    phases: tuple[float, ...] = (0.0,)

    @property
    def categorical(self) -> bool:
        """Whether the magnitudes are named variants rather than numbers."""
        return any(isinstance(m, str) for m in self.magnitudes)

    def label(self, magnitude: Magnitude) -> str:
        """A magnitude with its unit, for tables and the summary."""
        if isinstance(magnitude, str):
            return magnitude
        return f"{magnitude:g} {self.unit}".strip()


def _push(variant: str, magnitude: Magnitude, phase: float, ctx: Context) -> Trial:
    at = ctx.push_at_s + phase * ctx.period_s
    return Trial(push=(float(magnitude), variant, round(at, 6), PUSH_DURATION_S))


def _slope(variant: str, magnitude: Magnitude, phase: float, ctx: Context) -> Trial:
    from marta import scenes

    deg = float(magnitude)
    return Trial(scene=(f"slope_{variant}_{deg:g}deg", lambda: scenes.slope(deg, variant)))


def _bumps(variant: str, magnitude: Magnitude, phase: float, ctx: Context) -> Trial:
    from marta import scenes

    mm, layout = float(magnitude), ctx.bump_layout
    return Trial(scene=(f"bumps_{mm:g}mm_s{layout}", lambda: scenes.bumps(mm, layout)))


def _latency(variant: str, magnitude: Magnitude, phase: float, ctx: Context) -> Trial:
    return Trial(latency_ms=float(magnitude))


#: Contact variants: label -> (scene name, cone, impratio, solref scale).
CONTACT_VARIANTS: dict[str, tuple[str, str, float, float]] = {
    "pyramidal (reference)": ("contact_pyramidal", "pyramidal", 1.0, 1.0),
    "elliptic, impratio 1": ("contact_elliptic_i1", "elliptic", 1.0, 1.0),
    "elliptic, impratio 10": ("contact_elliptic_i10", "elliptic", 10.0, 1.0),
    "time constant x2": ("contact_solref_x2", "pyramidal", 1.0, 2.0),
}


def _contact(variant: str, magnitude: Magnitude, phase: float, ctx: Context) -> Trial:
    from marta import scenes

    name, cone, impratio, solref = CONTACT_VARIANTS[str(magnitude)]
    return Trial(scene=(name, lambda: scenes.contact(cone, impratio, solref)))


def _long(variant: str, magnitude: Magnitude, phase: float, ctx: Context) -> Trial:
    return Trial(seconds=float(magnitude))


_DIRS = ("+x", "-x", "+y", "-y")

#: The suite, in report order.
SUITE: tuple[Factor, ...] = (
    Factor(
        "push", "N", (2.5, 5.0, 10.0, 15.0, 20.0), (10.0,), _DIRS, _push,
        f"{PUSH_DURATION_S:g} s chest pushes (+x forward, +y to the robot's left) at "
        f"{PUSH_AT_S:g} s + 0, T/3, 2T/3; survival pooled over the phases",
        PUSH_PHASES,
    ),
    Factor(
        "slope", "deg", (0.5, 1.0, 2.0, 3.0, 4.0, 5.0), (3.0,), ("up", "down", "left", "right"),
        _slope, "planar floor rising ahead (up), behind (down), to the left or to the right",
    ),
    Factor(
        "bumps", "mm", (1.0, 2.0, 3.0, 5.0, 7.0, 10.0), (5.0,), ("random bumps",), _bumps,
        f"seeded random boxes over 20 % of the path (layout seed {BUMP_LAYOUT_SEED})",
    ),
    Factor(
        "latency", "ms", (0.0, 10.0, 20.0, 30.0, 40.0), (20.0,), ("latency",), _latency,
        "actuator latency: targets reach the servos this much later",
    ),
    Factor(
        "contact", "", tuple(CONTACT_VARIANTS), ("elliptic, impratio 10",), ("contact",),
        _contact, "the flat floor under other contact models (MuJoCo's cone, impratio, solref)",
    ),
    Factor(
        "long", "s", (LONG_WALK_S,), (2 * QUICK_SECONDS,), ("flat floor",), _long,
        f"a long walk on the flat floor ({LONG_WALK_S:g} s; quick: {2 * QUICK_SECONDS:g} s)",
    ),
)  # fmt: skip
FACTORS: dict[str, Factor] = {f.name: f for f in SUITE}


@dataclass(frozen=True)
class Acceptance:
    """One item of the acceptance bar: a cell (or cells) that must survive.

    Attributes:
        factor: The factor's name.
        magnitude: Its magnitude.
        variants: The variants that must all survive (all of the factor's when empty).
        phase: The push phase (pushes only).
    """

    factor: str
    magnitude: Magnitude
    variants: tuple[str, ...] = ()
    phase: float = 0.0


#: The issue's acceptance bar for a feedback controller (each >= `SURVIVAL_BAR`).
ACCEPTANCE: tuple[Acceptance, ...] = (
    Acceptance("slope", 3.0),
    Acceptance("bumps", 5.0),
    Acceptance("push", 10.0, phase=0.0),
    Acceptance("latency", 20.0),
    Acceptance("contact", "elliptic, impratio 10"),
)


# ------------------------------------------------------------------ cells
CellKey = tuple[str, str, float, Magnitude, str]


@dataclass
class Cell:
    """One cell: a factor's variant at one magnitude (and push phase), and its trials.

    Attributes:
        factor: The factor's name.
        variant: Direction or variant.
        phase: Push phase (fraction of the period; 0 for other factors).
        magnitude: The magnitude.
        trial: What it changes.
        seconds: Trial length [s].
        result: `marta.walk`'s figures, once run.
    """

    factor: str
    variant: str
    phase: float
    magnitude: Magnitude
    trial: Trial
    seconds: float
    result: dict[str, Any] | None = None

    @property
    def key(self) -> CellKey:
        """Identity of the cell (its seeds depend on nothing else).

        With the scene's name: a check over several bump layouts has one cell per layout
        of one variant and magnitude, and each must walk its own floor.
        """
        scene = self.trial.scene[0] if self.trial.scene is not None else ""
        return (self.factor, self.variant, self.phase, self.magnitude, scene)

    @property
    def survival(self) -> float:
        """Fraction of its trials that stayed up."""
        assert self.result is not None
        rows = self.result["trials"]
        return sum(not t["fell"] for t in rows) / len(rows)


def _scene_path(out_dir: Path, trial: Trial) -> Path | None:
    return None if trial.scene is None else out_dir / "scenes" / f"{trial.scene[0]}.xml"


def _task(cell: Cell, gait: Gait, trials: int, seed: int, out_dir: Path) -> dict[str, Any]:
    scene = _scene_path(out_dir, cell.trial)
    return {
        "gait": gait,
        "trials": trials,
        "seconds": cell.seconds,
        "seed": seed,
        "scene": None if scene is None else str(scene),
        "latency_ms": cell.trial.latency_ms,
        "push": cell.trial.push,
    }


#: Trials per pool task: a cell's trials are walked in parts of this many, so that a walk
#: told to stop (`check_bar`'s `stop_below`) can stop inside a one-cell item, and the pool's
#: last tasks are short. The parts are the whole cell's trials (same seeds, same strata), so
#: the results are the same for any part size (RESULTS §30).
TRIALS_PER_TASK = 2

#: The per-trial figures a cell keeps (`marta.walk`'s rows, less the fitness and conditions).
_CELL_KEYS = ("seed", "fell", "time_s", "dx_m", "dy_m", "status", "perturbation")


def _run_cell(task: Mapping[str, Any]) -> dict[str, Any]:
    """Walk some trials of one cell (in a worker process, or here with one worker).

    ``task["indices"]``: which of the cell's ``task["trials"]`` trials (all if absent).
    Returns their `marta.walk` rows (less the conditions) and the scene's hash.
    """
    from marta.api import Push, walk

    push = None if task["push"] is None else Push(*task["push"])
    res = walk(
        task["gait"],
        trials=task["trials"],
        seconds=task["seconds"],
        seed=task["seed"],
        scene=task["scene"],
        latency_ms=task["latency_ms"],
        push=push,
        say=None,
        indices=task.get("indices"),
    )
    return {
        "rows": [{k: t[k] for k in (*_CELL_KEYS, "fitness")} for t in res.trials],
        "scene_sha256": res.conditions.get("scene_sha256"),
    }


def _cell_result(parts: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """A cell's result from its parts' (`_run_cell`), in trial order: trials, means, hash."""
    from marta.rollout import aggregate_trials

    rows = [r for p in parts for r in p["rows"]]
    return {
        "trials": [{k: t[k] for k in _CELL_KEYS} for t in rows],
        "mean": aggregate_trials(rows),
        "scene_sha256": parts[0]["scene_sha256"],
    }


#: (cell, first trial) of one pool task.
_Part = tuple[CellKey, int]


class _Runner:
    """Runs batches of cells, serially (one worker) or on a spawn process pool.

    Results never depend on the worker count: a cell's trials are a function of the cell
    and the suite's seed only, and each batch's results are stored by cell, not by arrival.
    A cell already run (a bisection force that is also a grid force) is not run again. Each
    cell is walked in parts of `TRIALS_PER_TASK` trials.
    """

    def __init__(self, workers: int, make_task: Callable[[Cell], dict[str, Any]], bar: Any):
        self.workers = workers
        self.make_task = make_task
        self.bar = bar
        self.pool: ProcessPoolExecutor | None = None
        self.done: dict[CellKey, dict[str, Any]] = {}

    def __enter__(self) -> _Runner:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)

    def batch(
        self,
        cells: Sequence[Cell],
        stop: Callable[[Mapping[CellKey, list[dict[str, Any]]]], bool] | None = None,
    ) -> bool:
        """Run every cell not run yet.

        The cells' first parts first (the longest cell's first), then their second parts,
        and so on: every item has walked some trials early, for `stop`. `stop`, if given, is
        asked after each part with the trials walked so far, by cell (a finished cell's are
        all its trials, in order); once it says yes the parts not started are dropped
        (those running finish) and the cells not finished keep ``result`` None. Returns
        whether it stopped.
        """
        todo: dict[CellKey, Cell] = {}
        for c in cells:
            if c.key not in self.done:
                todo.setdefault(c.key, c)
        tasks = {k: self.make_task(c) for k, c in todo.items()}
        longest = sorted(todo, key=lambda k: -todo[k].seconds)
        width = max((t["trials"] for t in tasks.values()), default=0)
        per_task = TRIALS_PER_TASK
        order: list[_Part] = [
            (k, i) for i in range(0, width, per_task) for k in longest if i < tasks[k]["trials"]
        ]
        parts: dict[CellKey, dict[int, dict[str, Any]]] = {k: {} for k in todo}

        def part(p: _Part) -> dict[str, Any]:
            k, i = p
            n = tasks[k]["trials"]
            return {**tasks[k], "indices": list(range(i, min(i + per_task, n)))}

        def finish(p: _Part, result: dict[str, Any]) -> bool:
            """Keep a part's result; ask `stop`."""
            k, i = p
            parts[k][i] = result
            got = parts[k]
            self.bar.update(len(result["rows"]))  # trials: a cell's last part comes late
            if sum(len(r["rows"]) for r in got.values()) == tasks[k]["trials"]:
                self.done[k] = _cell_result([got[j] for j in sorted(got)])
            if stop is None:
                return False
            walked = {**{key: [r for j in sorted(ps) for r in ps[j]["rows"]]
                         for key, ps in parts.items() if ps},
                      **{key: d["trials"] for key, d in self.done.items()}}  # fmt: skip
            return stop(walked)

        stopped = False
        if self.workers <= 1 or len(order) <= 1:
            for p in order:
                if finish(p, _run_cell(part(p))):
                    stopped = True
                    break
        elif order:
            if self.pool is None:
                # spawn, not fork: MuJoCo and OpenGL state must not be copied into workers.
                self.pool = ProcessPoolExecutor(self.workers, mp_context=get_context("spawn"))
            futures: dict[Future[dict[str, Any]], _Part] = {
                self.pool.submit(_run_cell, part(p)): p for p in order
            }
            pending = set(futures)
            while pending:
                finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in finished:
                    if not f.cancelled() and finish(futures[f], f.result()) and not stopped:
                        stopped = True
                        for g in pending:
                            g.cancel()  # the running ones cannot be, and are waited for
        for c in cells:
            c.result = self.done.get(c.key)
        return stopped


# ------------------------------------------------------------------ result
@dataclass
class SuiteResult:
    """The suite's outcome (what ``robustness.json`` holds).

    Attributes:
        gait: The gait's label, source, genome and period.
        settings: Trials, seconds, seed, quick, factors and the suite's constants.
        factors: Per factor: unit, variants, magnitudes, cells, per-variant summary (and the
            push bisection).
        acceptance: The acceptance bar's items, each with its survival and verdict.
        out_dir: Where the files went.
        files: The files written (name -> path).
        wall_s: Wall time [s] (not in the JSON, which is identical for any worker count).
    """

    gait: dict[str, Any]
    settings: dict[str, Any]
    factors: dict[str, dict[str, Any]]
    acceptance: list[dict[str, Any]]
    out_dir: Path
    files: dict[str, Path] = field(default_factory=dict)
    wall_s: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """The content of ``robustness.json``."""
        return {
            "format": FORMAT,
            "gait": self.gait,
            "settings": self.settings,
            "acceptance": self.acceptance,
            "factors": self.factors,
        }

    def summary_lines(self) -> list[str]:
        """One line per factor: the magnitudes each variant survives (>= 90 % of trials)."""
        lines = []
        pct = f"{SURVIVAL_BAR:.0%}"
        for name, f in self.factors.items():
            unit = f" [{f['unit']}]" if f["unit"] else ""
            parts = []
            for v, s in f["summary"].items():
                ok = ", ".join(_mag_text(m) for m in s["survived"]) or "none"
                parts.append(f"{v}: {ok}" if len(f["summary"]) > 1 else ok)
            line = f"{name}{unit} survived (>= {pct}): " + "; ".join(parts)
            if "bisection" in f:
                imp = ", ".join(
                    f"{d} {'>=' if b['bound'] == 'lower' else ''}{b['impulse_ns']:.2f}"
                    for d, b in f["bisection"].items()
                )
                line += f"; largest impulse [N s]: {imp}"
            lines.append(line)
        bar = [a for a in self.acceptance if a["survival"] is not None]
        if bar:
            passed = sum(a["passed"] for a in bar)
            lines.append(
                f"acceptance bar: {passed}/{len(bar)} passed ("
                + ", ".join(f"{a['item']} {a['survival']:.0%}" for a in bar)
                + ")"
            )
        return lines

    def summary(self) -> str:
        """A short human summary."""
        return "\n".join(self.summary_lines())


def _mag_text(m: Magnitude) -> str:
    return m if isinstance(m, str) else f"{m:g}"


# ------------------------------------------------------------------ checks
def parse_factors(factors: str | Iterable[str] | None) -> tuple[str, ...]:
    """The factors to run, in suite order.

    Args:
        factors: Names (a comma-separated string or an iterable), or None for all.

    Raises:
        MartaInputError: an unknown or empty list of factors.
    """
    if factors is None:
        return tuple(FACTORS)
    names = [n.strip() for n in factors.split(",")] if isinstance(factors, str) else list(factors)
    names = [n for n in names if n]
    unknown = [n for n in names if n not in FACTORS]
    if unknown:
        raise MartaInputError(
            f"factors: unknown {', '.join(map(repr, unknown))}; allowed: {', '.join(FACTORS)}"
        )
    if not names:
        raise MartaInputError(f"factors: none given; allowed: {', '.join(FACTORS)}")
    return tuple(n for n in FACTORS if n in names)


def check_out_dir(out_dir: str | os.PathLike[str]) -> Path:
    """The output folder: a writable directory, or creatable under a writable one.

    Raises:
        MartaInputError: it is a file, or no writable folder holds it.
    """
    p = Path(out_dir)
    if p.exists() and not p.is_dir():
        raise MartaInputError(f"--out {p} is not a directory")
    probe = p
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir() or not os.access(probe, os.W_OK | os.X_OK):
        raise MartaInputError(f"--out {p}: {probe} is not a writable directory")
    return p


def _training_seeds(gait: Gait) -> set[int]:
    """Seeds the gait's file says it was trained, selected or validated with."""
    seeds: set[int] = set()
    run = gait.meta.get("run")
    if isinstance(run, Mapping) and isinstance(run.get("seed"), int):
        seeds.add(int(run["seed"]))
    prov = gait.meta.get("provenance")
    commands = prov.get("commands", []) if isinstance(prov, Mapping) else []
    validation = gait.meta.get("validation")
    if isinstance(validation, Mapping):
        commands = [*commands, str(validation.get("command", ""))]
    for c in commands:
        seeds.update(int(s) for s in re.findall(r"--seed[ =](\d+)", str(c)))
    return seeds


def _check_seed_and_workers(g: Gait, seed: int, workers: int | None) -> int:
    """A held-out seed and a worker count (default: one per CPU), checked."""
    check_seed("seed", seed)
    if seed in _training_seeds(g):
        raise MartaInputError(f"seed = {seed} is one the gait was trained or tested with")
    workers = (os.cpu_count() or 1) if workers is None else workers
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= 4096:
        raise MartaInputError(f"workers = {workers!r} must be an integer in [1, 4096]")
    return workers


def off_bar_problem(seed: int, bump_layouts: Sequence[int] = ()) -> str | None:
    """Why a seed and bump layouts are not off the bar, or None when they are.

    For the scripts that choose a setting on trials the bar never walks (the choice is then
    judged once on the bar): the bar's trial seed is `DEFAULT_SEED` and its bump layouts
    are `BUMP_LAYOUT_SEED` and up.
    """
    if seed == DEFAULT_SEED or any(x >= BUMP_LAYOUT_SEED for x in bump_layouts):
        return (
            f"seed {DEFAULT_SEED} and bump layouts {BUMP_LAYOUT_SEED}+ are the bar's; choose others"
        )
    return None


# ------------------------------------------------------------------ the suite
def plan(
    factors: Sequence[str], ctx: Context, *, seconds: float, quick: bool
) -> dict[str, list[Cell]]:
    """The grid cells of each factor (the push bisection comes after them)."""
    cells: dict[str, list[Cell]] = {}
    for name in factors:
        f = FACTORS[name]
        mags = f.quick if quick else f.magnitudes
        phases = f.phases[:1] if quick else f.phases
        out = []
        for v in f.variants:
            for ph in phases:
                for m in mags:
                    t = f.build(v, m, ph, ctx)
                    out.append(Cell(name, v, ph, m, t, t.seconds or seconds))
        cells[name] = out
    return cells


def run_suite(
    gait: Gait | str | os.PathLike[str] | None = None,
    *,
    out_dir: str | os.PathLike[str],
    trials: int | None = None,
    seconds: float | None = None,
    seed: int = DEFAULT_SEED,
    quick: bool = False,
    factors: str | Iterable[str] | None = None,
    workers: int | None = None,
    progress: bool = True,
) -> SuiteResult:
    """Walk a gait through the robustness suite and write its files into `out_dir`.

    Args:
        gait: A `Gait`, a gait file or run directory, or None for the shipped gait.
        out_dir: Output folder (created; robustness.json, PNGs, HTML, scenes/).
        trials: Trials per cell, in [1, 1000]; default 10 (quick: 2).
        seconds: Trial length [s]; default 20 (quick: 4). Pushes need it past the last push.
        seed: Seed of every cell's trials, in [0, 2**63); not one the gait was trained with.
        quick: A tiny subset (one magnitude per factor, one push phase, one bisection step).
        factors: The factors to run (names or "push,slope,..."); default all of `SUITE`.
        workers: Worker processes (default: one per CPU); never changes the result.
        progress: Show progress on stderr.

    Raises:
        MartaInputError: bad input, found before any trial runs.
    """
    from marta.api import _as_gait
    from marta.progress import progress as progress_bar

    t0 = time.perf_counter()
    g = _as_gait(gait)
    names = parse_factors(factors)
    trials = (QUICK_TRIALS if quick else DEFAULT_TRIALS) if trials is None else trials
    if isinstance(trials, bool) or not isinstance(trials, int) or not 1 <= trials <= 1000:
        raise MartaInputError(f"trials = {trials!r} must be an integer in [1, 1000]")
    seconds = float((QUICK_SECONDS if quick else DEFAULT_SECONDS) if seconds is None else seconds)
    if not 0.01 <= seconds <= 3600:
        raise MartaInputError(f"seconds = {seconds:g} is outside [0.01, 3600]")
    workers = _check_seed_and_workers(g, seed, workers)
    out = check_out_dir(out_dir)
    ctx = Context(period_s=float(g.genome[0]), seconds=seconds, quick=quick)
    grid = plan(names, ctx, seconds=seconds, quick=quick)
    last_push = max(
        (c.trial.push[2] + c.trial.push[3] for cs in grid.values() for c in cs if c.trial.push),
        default=0.0,
    )
    if last_push >= seconds:
        raise MartaInputError(
            f"seconds = {seconds:g}: the pushes end at {last_push:.2f} s; give a longer trial "
            "or leave out the push factor"
        )

    out.mkdir(parents=True, exist_ok=True)
    for cs in grid.values():
        for c in cs:
            path = _scene_path(out, c.trial)
            if c.trial.scene is not None and path is not None and not path.exists():
                from marta.scenes import write_scene

                write_scene(c.trial.scene[1](), path)

    steps = 1 if quick else BISECTION_STEPS
    n_phases = 1 if quick else len(PUSH_PHASES)
    # The bisection's cells at most: its steps, and a first one at twice the largest grid
    # force where that survives (a force already run is not run again).
    n_bisect = len(FACTORS["push"].variants) * n_phases * (steps + 1) if "push" in grid else 0
    total = sum(len(cs) for cs in grid.values()) + n_bisect
    bar = progress_bar(total * trials, desc="robustness", unit="trial", quiet=not progress)

    def make_task(c: Cell) -> dict[str, Any]:
        return _task(c, g, trials, seed, out)

    with bar, _Runner(min(workers, max(total, 1)), make_task, bar) as runner:
        runner.batch([c for cs in grid.values() for c in cs])
        bisection = _bisect(grid["push"], ctx, seconds, steps, runner) if "push" in grid else None
    record = (trials, seed, g.source)
    factors_out = {n: _factor_dict(FACTORS[n], grid[n], out, record) for n in names}
    if bisection is not None:
        factors_out["push"]["bisection"] = bisection
    res = SuiteResult(
        gait={
            "label": g.label,
            "source": g.source,
            "genome": [float(x) for x in g.genome],
            "period_s": ctx.period_s,
        },
        settings={
            "trials": trials,
            "seconds": seconds,
            "seed": seed,
            "quick": quick,
            "factors": list(names),
            "survival_bar": SURVIVAL_BAR,
            "push_at_s": ctx.push_at_s,
            "push_duration_s": PUSH_DURATION_S,
            "push_phases": list(PUSH_PHASES[:1] if quick else PUSH_PHASES),
            "bisection_steps": steps,
            "bump_layout_seed": BUMP_LAYOUT_SEED,
            "seeds": "every cell walks marta.walk(seed=seed): the same trials in every cell",
        },
        factors=factors_out,
        acceptance=_acceptance(grid),
        out_dir=out,
    )
    res.files = _write_outputs(res)
    res.wall_s = time.perf_counter() - t0
    return res


#: Format of ``bar.json`` (`check_bar`).
BAR_FORMAT = "marta-bar/1"
#: The bar's flat-floor test: trial length [s], least mean dx [m], largest |dy| / dx.
BAR_FLAT_SECONDS, BAR_FLAT_DX_M, BAR_FLAT_DY_RATIO = 35.0, 7.0, 0.15


@dataclass
class BarResult:
    """`check_bar`'s verdict: every acceptance item and the flat-floor test.

    Attributes:
        items: One dict per `ACCEPTANCE` item (``item``, ``survival``, ``passed``,
            ``per_variant``), then the flat floor's (``trials_up``, ``mean_dx_m``, ...).
        passed: Whether every item passed.
        settings: Trials, trial length and seed.
        out_dir: Where bar.json and the scenes were written.
        wall_s: Wall time [s].
        stopped_below: Set when the walk was stopped (`check_bar`'s `stop_below`): its
            weakest item's margin is certainly below this, and `items` is empty.
    """

    items: list[dict[str, Any]]
    passed: bool
    settings: dict[str, Any]
    out_dir: Path
    wall_s: float = 0.0
    stopped_below: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """The content of bar.json."""
        return {
            "format": BAR_FORMAT,
            "passed": self.passed,
            "items_passed": sum(bool(i["passed"]) for i in self.items),
            "items": self.items,
            "settings": self.settings,
            **({"stopped_below": self.stopped_below} if self.stopped_below is not None else {}),
        }

    def summary(self) -> str:
        """One line per item, for the terminal."""
        if self.stopped_below is not None:
            return f"bar: stopped, an item's margin is below {self.stopped_below:.3f}"
        lines = []
        for i in self.items:
            mark = "pass" if i["passed"] else "FAIL"
            if "survival" in i:
                per = i.get("per_variant") or {}
                detail = ", ".join(f"{k} {v:.0%}" for k, v in per.items()) if len(per) > 1 else ""
                surv = "-" if i["survival"] is None else f"{i['survival']:.0%}"
                lines.append(f"  {mark}  {i['item']}: {surv}" + (f" ({detail})" if detail else ""))
            else:
                lines.append(
                    f"  {mark}  {i['item']}: {i['trials_up']}/{i['trials']} up, "
                    f"dx {i['mean_dx_m']:.2f} m, |dy| {i['mean_abs_dy_m']:.2f} m"
                )
        n = sum(bool(i["passed"]) for i in self.items)
        head = f"bar: {n}/{len(self.items)} items passed" + (" (PASSED)" if self.passed else "")
        return "\n".join([head, *lines])


def check_bar(
    gait: Gait | str | os.PathLike[str] | None = None,
    *,
    out_dir: str | os.PathLike[str],
    trials: int = DEFAULT_TRIALS,
    seconds: float = DEFAULT_SECONDS,
    seed: int = DEFAULT_SEED,
    workers: int | None = None,
    progress: bool = True,
    bump_layouts: Sequence[int] = (BUMP_LAYOUT_SEED,),
    stop_below: float | None = None,
) -> BarResult:
    """Walk a gait through the acceptance bar only: `ACCEPTANCE`'s cells and the flat floor.

    The bar is the issue's: at least `SURVIVAL_BAR` of `trials` trials of `seconds` up on
    3 deg slopes in four directions, 5 mm bumps, a 10 N, 0.1 s chest push at 8 s in four
    directions, 20 ms of latency and an elliptic cone with impratio 10; and on the flat
    floor, `trials` trials of `BAR_FLAT_SECONDS` all up with mean dx >= `BAR_FLAT_DX_M` and
    mean |dy| < `BAR_FLAT_DY_RATIO` dx. The same cells as `run_suite`'s (same seeds, same
    scenes), without the sweeps, so it costs about a tenth of the suite.

    Args:
        gait: A `Gait`, a gait file or run directory, or None for the shipped gait.
        out_dir: Output folder (bar.json, scenes/).
        trials: Trials per item, in [1, 1000].
        seconds: Trial length of the disturbed items [s]; longer than the push's end.
        seed: Seed of every item's trials; not one the gait was trained or tested with.
        workers: Worker processes (default: one per CPU); never changes the result.
        progress: Show progress on stderr.
        bump_layouts: Seeds of the bumps item's layouts, its survival pooled over them: the
            bar's (`BUMP_LAYOUT_SEED`), or (for a check of the same shape off the bar, such
            as a recipe's gate) layouts below it, with a `seed` other than `DEFAULT_SEED`.
        stop_below: Stop as soon as the walked cells prove that the weakest item's
            `item_margin` is below this (for a search that only wants the gait if it beats
            one it has: a recipe's polish); the result then has no items and
            ``stopped_below`` set. Whether it stops depends on the trials only, never on
            the worker count; how many cells it walked first does.

    Raises:
        MartaInputError: bad input, found before any trial runs.
    """
    from marta.api import _as_gait
    from marta.progress import progress as progress_bar
    from marta.scenes import write_scene

    t0 = time.perf_counter()
    g = _as_gait(gait)
    if isinstance(trials, bool) or not isinstance(trials, int) or not 1 <= trials <= 1000:
        raise MartaInputError(f"trials = {trials!r} must be an integer in [1, 1000]")
    seconds = float(seconds)
    if not PUSH_AT_S + PUSH_DURATION_S < seconds <= 3600:
        raise MartaInputError(
            f"seconds = {seconds:g} must be in ({PUSH_AT_S + PUSH_DURATION_S:g}, 3600]: the "
            "bar's pushes end there"
        )
    raw: Any = bump_layouts  # checked below: a user may pass anything
    layouts: list[int] = list(raw) if isinstance(raw, (list, tuple)) else [raw]
    if (
        not layouts
        or len(set(layouts)) != len(layouts)
        or any(
            isinstance(x, bool) or not isinstance(x, int) or not 0 <= x <= BUMP_LAYOUT_SEED
            for x in layouts
        )
    ):
        # 1000 and up is the bar's documented range, kept free for it.
        raise MartaInputError(
            f"bump_layouts = {bump_layouts!r} must be distinct integers in "
            f"[0, {BUMP_LAYOUT_SEED}] ({BUMP_LAYOUT_SEED}: the bar's), at least one"
        )
    workers = _check_seed_and_workers(g, seed, workers)
    out = check_out_dir(out_dir)
    grid, flat = _bar_cells(float(g.genome[0]), seconds, layouts)
    out.mkdir(parents=True, exist_ok=True)
    for cs in grid.values():
        for c in cs:
            path = _scene_path(out, c.trial)
            if c.trial.scene is not None and path is not None and not path.exists():
                write_scene(c.trial.scene[1](), path)
    cells = [c for cs in grid.values() for c in cs] + [flat]
    stop = None
    if stop_below is not None:
        threshold = float(stop_below)

        def stop(walked: Mapping[CellKey, list[dict[str, Any]]]) -> bool:
            return _weakest_bound(grid, flat, trials, walked) < threshold

    bar = progress_bar(len(cells) * trials, desc="bar", unit="trial", quiet=not progress)
    with bar, _Runner(min(workers, len(cells)), lambda c: _task(c, g, trials, seed, out), bar) as r:
        stopped = r.batch(cells, stop)
    settings = {
        "trials": trials,
        "seconds": seconds,
        "flat_seconds": BAR_FLAT_SECONDS,
        "seed": seed,
        "bump_layouts": layouts,
        "survival_bar": SURVIVAL_BAR,
        "gait": {"label": g.label, "source": g.source, "genome": [float(x) for x in g.genome]},
    }
    if stopped:
        # No items: which cells had finished depends on the workers' timing.
        res = BarResult([], False, settings, out, stopped_below=threshold)
        atomic_write_json(out / "bar.json", res.to_dict())
        res.wall_s = time.perf_counter() - t0
        return res
    items = _acceptance(grid)
    assert flat.result is not None
    rows = flat.result["trials"]
    up = sum(not t["fell"] for t in rows)
    dx = sum(t["dx_m"] for t in rows) / len(rows)
    ady = sum(abs(t["dy_m"]) for t in rows) / len(rows)
    items.append(
        {
            "item": f"flat floor {BAR_FLAT_SECONDS:g} s: all up, dx >= {BAR_FLAT_DX_M:g} m, "
            f"|dy| < {BAR_FLAT_DY_RATIO:g} dx",
            "trials_up": up,
            "trials": len(rows),
            "mean_dx_m": dx,
            "mean_abs_dy_m": ady,
            "passed": up == len(rows) and dx >= BAR_FLAT_DX_M and ady < BAR_FLAT_DY_RATIO * dx,
        }
    )
    res = BarResult(
        items=items,
        passed=all(bool(i["passed"]) for i in items),
        settings=settings,
        out_dir=out,
    )
    atomic_write_json(out / "bar.json", res.to_dict())
    res.wall_s = time.perf_counter() - t0
    return res


def _bar_cells(
    period: float, seconds: float, layouts: Sequence[int]
) -> tuple[dict[str, list[Cell]], Cell]:
    """`check_bar`'s cells, by factor, and its flat-floor cell.

    Args:
        period: The gait's period `T` [s] (a push's phase is a fraction of it).
        seconds: Trial length of the disturbed items [s].
        layouts: Bump layout seeds: one bumps cell each, the item pooling their trials.
    """
    grid: dict[str, list[Cell]] = {}
    for a in ACCEPTANCE:
        f = FACTORS[a.factor]
        for layout in layouts if a.factor == "bumps" else layouts[:1]:
            ctx = Context(period, seconds, quick=False, bump_layout=layout)
            for v in a.variants or f.variants:
                t = f.build(v, a.magnitude, a.phase, ctx)
                grid.setdefault(a.factor, []).append(
                    Cell(a.factor, v, a.phase, a.magnitude, t, t.seconds or seconds)
                )
    flat = Cell("long", "flat floor", 0.0, BAR_FLAT_SECONDS, Trial(), BAR_FLAT_SECONDS)
    return grid, flat


def item_margin(item: Mapping[str, Any]) -> float:
    """How near a bar item is to its threshold: 1 at it, above 1 beyond it.

    A survival item's worst variant's survival over `SURVIVAL_BAR`. The flat floor's, with a
    trial down, its fraction of trials up (all must stay up); with all up, the lesser of its
    distance over `BAR_FLAT_DX_M` and, where the item has its mean |dy|
    (``mean_abs_dy_m``), the drift it may have (`BAR_FLAT_DY_RATIO` dx) over the drift it
    had: seed 4's harden pick walked 7.23 m and failed its gate on a 1.16 m drift, which the
    distance alone did not show (RESULTS §27).
    """
    if "survival" in item:
        return float(item["survival"] or 0.0) / SURVIVAL_BAR
    dx = item["mean_dx_m"]
    if item["trials_up"] < item["trials"]:
        return min(item["trials_up"] / item["trials"], dx / BAR_FLAT_DX_M)
    margin = dx / BAR_FLAT_DX_M
    ady = item.get("mean_abs_dy_m")
    if ady:  # None (a file from before it was kept) or 0: no drift to measure
        margin = min(margin, BAR_FLAT_DY_RATIO * dx / ady)
    return margin


def _weakest_bound(
    grid: Mapping[str, list[Cell]],
    flat: Cell,
    trials: int,
    walked: Mapping[CellKey, list[dict[str, Any]]],
) -> float:
    """An upper bound of the bar's weakest `item_margin` (at most 1) from the trials `walked`.

    `walked`: each cell's trials walked so far (`_Runner.batch`'s parts). A survival item's
    worst variant pools its cells' trials, so each variant can at best keep up every trial
    not walked yet; the flat floor, all of whose trials must stay up, is bounded by its
    trials not down yet, and by its distance and drift once walked. Exact once every cell
    is walked.
    """
    bound = 1.0
    for a in ACCEPTANCE:
        cells = grid.get(a.factor, [])
        for v in a.variants or FACTORS[a.factor].variants:
            mine = [c for c in cells if c.variant == v]
            up = 0
            for c in mine:
                rows = walked.get(c.key, [])
                up += sum(not t["fell"] for t in rows) + trials - len(rows)
            if mine:
                bound = min(bound, up / (trials * len(mine)) / SURVIVAL_BAR)
    rows = walked.get(flat.key, [])
    if len(rows) == trials:
        up = sum(not t["fell"] for t in rows)
        dx = sum(t["dx_m"] for t in rows) / len(rows)
        ady = sum(abs(t["dy_m"]) for t in rows) / len(rows)
        flat_item = {"trials_up": up, "trials": len(rows), "mean_dx_m": dx, "mean_abs_dy_m": ady}
        bound = min(bound, item_margin(flat_item))
    elif any(t["fell"] for t in rows):
        # A fall caps the margin at the fraction up (`item_margin`), whatever the distance.
        bound = min(bound, (trials - sum(t["fell"] for t in rows)) / trials)
    return bound


def _bisect(
    cells: list[Cell], ctx: Context, seconds: float, steps: int, runner: _Runner
) -> dict[str, dict[str, Any]]:
    """Largest push force (and impulse) each direction survives, the phases pooled.

    Starts from the grid: the largest force below which every grid force survives and the
    next grid force (or twice the largest, tested first, when all survive); then halves
    that interval `steps` times. All directions advance together, one batch per step.
    """
    f = FACTORS["push"]
    phases = sorted({c.phase for c in cells})

    def pooled(cs: list[Cell]) -> float:
        rows = [t for c in cs for t in (c.result or {}).get("trials", [])]
        return sum(not t["fell"] for t in rows) / len(rows)

    def cells_at(d: str, force: float) -> list[Cell]:
        out = []
        for ph in phases:
            t = f.build(d, force, ph, ctx)
            out.append(Cell("push", d, ph, force, t, seconds))
        return out

    state: dict[str, dict[str, Any]] = {}
    for d in f.variants:
        forces = sorted({float(c.magnitude) for c in cells if c.variant == d})
        lo, hi = 0.0, None
        for force in forces:
            if (
                pooled([c for c in cells if c.variant == d and c.magnitude == force])
                >= SURVIVAL_BAR
            ):
                lo = force
            else:
                hi = force
                break
        state[d] = {"lo": lo, "hi": hi, "steps": [], "bound": "exact"}
    # All grid forces survived: does twice the largest?
    open_dirs = [d for d, s in state.items() if s["hi"] is None]
    if open_dirs:
        batch = {d: cells_at(d, round(2.0 * state[d]["lo"], 6)) for d in open_dirs}
        runner.batch([c for cs in batch.values() for c in cs])
        for d, cs in batch.items():
            s, force = state[d], 2.0 * state[d]["lo"]
            s["steps"].append({"force_n": force, "survival": pooled(cs)})
            if pooled(cs) >= SURVIVAL_BAR:
                s["lo"], s["bound"] = force, "lower"
            else:
                s["hi"] = force
    for _ in range(steps):
        active = [d for d, s in state.items() if s["hi"] is not None]
        batch = {d: cells_at(d, round(0.5 * (state[d]["lo"] + state[d]["hi"]), 6)) for d in active}
        runner.batch([c for cs in batch.values() for c in cs])
        for d, cs in batch.items():
            s = state[d]
            force = float(cs[0].magnitude)
            surv = pooled(cs)
            s["steps"].append({"force_n": force, "survival": surv})
            if surv >= SURVIVAL_BAR:
                s["lo"] = force
            else:
                s["hi"] = force
    return {
        d: {
            "force_n": s["lo"],
            "impulse_ns": round(s["lo"] * PUSH_DURATION_S, 6),
            "first_failing_force_n": s["hi"],
            "bound": s["bound"],
            "steps": s["steps"],
        }
        for d, s in state.items()
    }


def _pooled(cells: Sequence[Cell]) -> tuple[int, int]:
    rows = [t for c in cells for t in (c.result or {}).get("trials", [])]
    return sum(not t["fell"] for t in rows), len(rows)


def _command(cell: Cell, out: Path, trials: int, seed: int, source: str | None) -> str:
    """The ``marta walk`` command line that reproduces the cell's trials."""
    parts = ["marta walk"]
    if source:
        parts.append(f"--genome {source}")
    parts.append(f"--trials {trials} --seconds {cell.seconds:g} --seed {seed}")
    scene = _scene_path(out, cell.trial)
    if scene is not None:
        parts.append(f"--scene {scene}")
    if cell.trial.latency_ms:
        parts.append(f"--latency-ms {cell.trial.latency_ms:g}")
    if cell.trial.push is not None:
        force, d, at, dur = cell.trial.push
        parts.append(f"--push-n {force:g} --push-dir {d} --push-at {at:g} --push-duration {dur:g}")
    return " ".join(parts)


def _cell_dict(cell: Cell, out: Path, record: tuple[int, int, str | None]) -> dict[str, Any]:
    assert cell.result is not None
    rows = cell.result["trials"]
    up = sum(not t["fell"] for t in rows)
    scene = _scene_path(out, cell.trial)
    d: dict[str, Any] = {
        "factor": cell.factor,
        "variant": cell.variant,
        "magnitude": cell.magnitude,
        "survival": up / len(rows),
        "trials_up": up,
        "trials": len(rows),
        "mean_dx_m": cell.result["mean"]["dx_m"],
        "mean_abs_dy_m": cell.result["mean"]["abs_dy_m"],
        "mean_time_s": cell.result["mean"]["time_s"],
        "seconds": cell.seconds,
        "conditions": {
            "scene": None if scene is None else f"scenes/{scene.name}",
            "scene_sha256": cell.result.get("scene_sha256"),
            "latency_ms": cell.trial.latency_ms,
            "push": None
            if cell.trial.push is None
            else dict(zip(("force_n", "dir", "at_s", "duration_s"), cell.trial.push, strict=True)),
        },
        "command": _command(cell, out, *record),
        "per_trial": rows,
    }
    if cell.factor == "push":
        d["phase"] = cell.phase
    return d


def _factor_dict(
    f: Factor, cells: list[Cell], out: Path, record: tuple[int, int, str | None]
) -> dict[str, Any]:
    """A factor's cells and, per variant, its pooled survival per magnitude."""
    mags = list(dict.fromkeys(c.magnitude for c in cells))
    summary: dict[str, Any] = {}
    for v in f.variants:
        surv: list[float] = []
        for m in mags:
            up, n = _pooled([c for c in cells if c.variant == v and c.magnitude == m])
            surv.append(up / n)
        passed = [m for m, s in zip(mags, surv, strict=True) if s >= SURVIVAL_BAR]
        largest = None
        if not f.categorical:
            for m, s in zip(mags, surv, strict=True):
                if s < SURVIVAL_BAR:
                    break
                largest = m
        summary[v] = {"survival": surv, "survived": passed, "up_to": largest}
    return {
        "unit": f.unit,
        "description": f.description,
        "variants": list(f.variants),
        "magnitudes": mags,
        "phases": sorted({c.phase for c in cells}) if f.name == "push" else None,
        "summary": summary,
        "cells": [_cell_dict(c, out, record) for c in cells],
    }


def _acceptance(grid: Mapping[str, list[Cell]]) -> list[dict[str, Any]]:
    out: list[dict[str, Any]] = []
    for a in ACCEPTANCE:
        f = FACTORS[a.factor]
        variants = a.variants or f.variants
        cells = [
            c
            for c in grid.get(a.factor, [])
            if c.magnitude == a.magnitude and c.variant in variants and c.phase == a.phase
        ]
        item = f"{a.factor} {f.label(a.magnitude)}"
        if len(f.variants) > 1:
            item += f" ({', '.join(variants)})"
        per = {v: _pooled([c for c in cells if c.variant == v]) for v in variants}
        if not cells or any(n == 0 for _, n in per.values()):
            out.append({"item": item, "survival": None, "passed": None, "per_variant": None})
            continue
        worst = min(up / n for up, n in per.values())
        out.append(
            {
                "item": item,
                "survival": worst,
                "passed": worst >= SURVIVAL_BAR,
                "per_variant": {v: up / n for v, (up, n) in per.items()},
                "trials": sum(n for _, n in per.values()),
            }
        )
    return out


# ------------------------------------------------------------------ outputs
def load_result(out_dir: str | os.PathLike[str]) -> SuiteResult:
    """Read a suite's ``robustness.json`` back (to redraw its plots and page, or compare).

    Raises:
        MartaInputError: no such file, or not a robustness result.
    """
    from marta.schemas import read_json

    out = Path(out_dir)
    d = read_json(out / "robustness.json", "robustness result")
    if not isinstance(d, dict) or d.get("format") != FORMAT:
        raise MartaInputError(f"{out / 'robustness.json'}: not a {FORMAT} file")
    return SuiteResult(d["gait"], d["settings"], d["factors"], d["acceptance"], out)


def rewrite_outputs(out_dir: str | os.PathLike[str]) -> dict[str, Path]:
    """Redraw a finished suite's plots and page from its ``robustness.json`` (no trials)."""
    return _write_outputs(load_result(out_dir))


def _write_outputs(res: SuiteResult) -> dict[str, Path]:
    out = res.out_dir
    files: dict[str, Path] = {"json": atomic_write_json(out / "robustness.json", res.to_dict())}
    for name, f in res.factors.items():
        files[name] = plot_factor(name, f, out / f"{name}.png")
    files["html"] = atomic_write_text(out / "robustness.html", render_html(res))
    return files


_COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b")


def plot_factor(name: str, f: Mapping[str, Any], path: Path) -> Path:
    """Survival [0-1] against magnitude, one line per variant (pushes: phases dashed)."""
    from marta.reporting.plots import _new_figure, _save, _style

    fig = _new_figure(7.0, 4.2)
    ax = fig.add_subplot(1, 1, 1)
    mags = f["magnitudes"]
    categorical = any(isinstance(m, str) for m in mags)
    xs = list(range(len(mags))) if categorical else [float(m) for m in mags]
    for i, (v, s) in enumerate(f["summary"].items()):
        colour = _COLOURS[i % len(_COLOURS)]
        if categorical:
            ax.bar(xs, s["survival"], color=colour, width=0.6)
            for x, y in zip(xs, s["survival"], strict=True):
                ax.annotate(f"{y:.0%}", (x, y), ha="center", va="bottom", fontsize=9)
            continue
        label = v if len(f["summary"]) > 1 else None
        pooled = len(f.get("phases") or []) > 1
        ax.plot(xs, s["survival"], "o-", color=colour, lw=2.2, label=label)
        if pooled:
            for ph in f["phases"]:
                ys = [
                    c["survival"] for c in f["cells"] if c["variant"] == v and c.get("phase") == ph
                ]
                ax.plot(xs, ys, ":", color=colour, lw=1.0, alpha=0.7)
        steps = (f.get("bisection") or {}).get(v, {}).get("steps", [])
        if steps:
            ax.plot([st["force_n"] for st in steps], [st["survival"] for st in steps], "x",
                    color=colour, ms=7, mew=1.6, label="bisection" if i == 0 else None)  # fmt: skip
    ax.axhline(SURVIVAL_BAR, color="#555", lw=0.8, ls="--")
    ax.set_ylim(-0.04, 1.1)
    if categorical:
        ax.set_xticks(xs, [str(m) for m in mags], fontsize=9)
    unit = f" [{f['unit']}]" if f["unit"] else ""
    xlabel = {"push": "push force", "slope": "inclination", "bumps": "bump height",
              "latency": "actuator latency", "long": "walk length"}.get(name, name)  # fmt: skip
    if name == "push":
        xlabel += f" [N] for {PUSH_DURATION_S:g} s"
        if len(f.get("phases") or []) > 1:
            xlabel += " (bold: phases pooled; dotted: each phase)"
    else:
        xlabel += unit
    _style(ax, xlabel=xlabel, ylabel="survival (fraction of trials up)", title=f"{name}")
    if len(f["summary"]) > 1:
        ax.legend(fontsize=8, ncols=2)
    return _save(fig, path)


def render_html(res: SuiteResult) -> str:
    """The static report page (no scripts; every link relative)."""
    from marta.reporting.html import _CSS, _e, _table

    s = res.settings
    g = res.gait
    parts = [
        "<!doctype html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>robustness: {_e(g['label'])}</title><style>{_CSS}</style></head><body><main>",
        f"<header><h1>Robustness suite: {_e(g['label'])}</h1><p>{_e(g['source'] or '')} · "
        f"{s['trials']} trials x {s['seconds']:g} s per cell, seed {s['seed']}"
        f"{' (quick)' if s['quick'] else ''}; a cell survives when &ge; "
        f"{s['survival_bar']:.0%} of its trials stay up. Data: "
        "<a href='robustness.json'>robustness.json</a>.</p></header>",
    ]
    bar = res.acceptance
    parts.append("<section><h2>Acceptance bar</h2>")
    parts.append(
        _table(
            ["item", "survival (worst variant)", "passed"],
            [
                [a["item"], "not run" if a["survival"] is None else f"{a['survival']:.0%}",
                 "–" if a["passed"] is None else ("yes" if a["passed"] else "no")]
                for a in bar
            ],
        )
    )  # fmt: skip
    parts.append("</section>")
    for name, f in res.factors.items():
        parts.append(f"<section><h2>{_e(name)}</h2><p class='note'>{_e(f['description'])}</p>")
        variants = list(f["summary"])
        unit = f" [{f['unit']}]" if f["unit"] else ""
        head = [f"magnitude{unit}", *variants]
        rows = []
        for i, m in enumerate(f["magnitudes"]):
            row: list[Any] = [m if isinstance(m, str) else f"{m:g}"]
            for v in variants:
                up, n = _pooled_dict(f["cells"], v, m)
                row.append(f"{up}/{n} ({f['summary'][v]['survival'][i]:.0%})")
            rows.append(row)
        parts.append("<div class='scroll'>" + _table(head, rows) + "</div>")
        if "bisection" in f:
            parts.append("<h3>Largest push survived (bisection, phases pooled)</h3>")
            parts.append(
                _table(
                    ["direction", "force [N]", "impulse [N s]", "first failing force [N]"],
                    [
                        [d, f"{'>= ' if b['bound'] == 'lower' else ''}{b['force_n']:.2f}",
                         f"{b['impulse_ns']:.3f}",
                         "–" if b["first_failing_force_n"] is None
                         else f"{b['first_failing_force_n']:.2f}"]
                        for d, b in f["bisection"].items()
                    ],
                )
            )  # fmt: skip
        parts.append(f"<img class='fig' src='{_e(name)}.png' alt='{_e(name)} survival'>")
        parts.append("</section>")
    parts.append(
        "<footer>Each cell's <code>marta walk</code> command and per-trial figures are in "
        "robustness.json; the scene files are in <a href='scenes/'>scenes/</a>.</footer>"
    )
    parts.append("</main></body></html>\n")
    return "\n".join(parts)


def _pooled_dict(cells: Sequence[Mapping[str, Any]], variant: str, m: Magnitude) -> tuple[int, int]:
    cs = [c for c in cells if c["variant"] == variant and c["magnitude"] == m]
    return sum(c["trials_up"] for c in cs), sum(c["trials"] for c in cs)
