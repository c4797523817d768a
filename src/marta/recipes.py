"""Training recipes: staged runs from a random population to a robust walker, one command.

A `Recipe` is data: an ordered tuple of `Stage`s. The first stage starts from a population
drawn uniformly at random in the genome's bounds (Table 6), never from a given genome;
every later stage starts from the previous stage's *pick*. A stage is an ordinary training
run (`marta.runs.Run`, with its own config.json, checkpoint and history) in
``DIR/stages/NN-name/``, followed, if the stage asks for it, by a re-test of its fittest
distinct genomes on fresh trials against the winner's curse (``selection.json``): the pick
is the one that stays up in the most fresh trials, then the fittest. A *gated* stage then
walks its pick through the gate (``gate.json``): the bar's items on a trial seed and a bump
layout of the recipe's own, never the bar's. The first pick that passes its gate ends the
recipe; without one, the recipe's gait is the gated pick nearest to passing
(`chosen_stage`). The recipe writes it as ``DIR/best.json``, a self-describing gait file,
and ends with `marta.robustness.check_bar` on it (``DIR/bar/bar.json``) where the recipe
says so.

    marta train --recipe robust --seed 1 --out runs/r1     # every stage, then the bar
    marta resume runs/r1                                   # continues at any point

Determinism: each stage's seed, and its selection's seed, derive from the recipe's seed
and the stage's index (`stage_seed`), so a recipe's result is a function of (recipe,
seed) only, whatever the backend, the worker count or where it was interrupted.

Files of a recipe directory (`RECIPE_FILES`): ``recipe.json`` (the recipe, its seed and
how the first population is drawn; written once), ``status.json``, ``stages/``,
``best.json``, ``bar/``, and what `marta report` adds (``report.html``, ``figures/``,
``best.mp4``, ``best_trial.npz``).
"""

from __future__ import annotations

import contextlib
import csv
import functools
import itertools
import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from marta.atomic import atomic_write_json
from marta.config import TrainConfig, check_seed, resolve, resolve_experiment, versions
from marta.errors import MartaInputError
from marta.experiments import parse_learn
from marta.gait import GAIT_FORMAT
from marta.rundir import (
    BEST,
    CONFIG,
    EVALUATIONS,
    REPORT_FILES,
    RUN_FILES,
    STATUS,
    read_json_object,
)
from marta.runs import LOCK

#: Format of ``recipe.json``.
RECIPE_FORMAT = "marta-recipe/1"
RECIPE = "recipe.json"
STAGES = "stages"
SELECTION = "selection.json"
SCAN = "scan.json"
BAR_DIR = "bar"
#: A restarted stage's attempts: each one's verdict and which went on (``NN-name/``).
ATTEMPTS, ATTEMPTS_FORMAT = "attempts.json", "marta-attempts/1"
#: A gated stage's check of its pick (``NN-name/gate.json``; its scenes in ``gate/``).
GATE, GATE_DIR = "gate.json", "gate"
#: The gate's bump layouts: three per recipe seed, below the bar's (1000+) and above every
#: training layout (501-505) and the probes' (601, 602). Three, pooled: one pick stood 30 %
#: on one layout and 90 % on the bar's (RESULTS §19), so one layout says little of bumps.
GATE_LAYOUTS, GATE_LAYOUTS_PER_SEED = range(700, 1000), 3
#: A polished stage's combinations (``NN-name/polish.json``; each one's walk in ``polish/``),
#: on bump layouts of their own: below training's (501-505), the gate's and the bar's.
POLISH, POLISH_DIR = "polish.json", "polish"
POLISH_LAYOUTS = range(300, 500)
#: Everything a recipe directory may hold (``--force`` replaces nothing else).
RECIPE_FILES: tuple[str, ...] = (RECIPE, STATUS, STAGES, BEST, BAR_DIR, *REPORT_FILES)


@dataclass(frozen=True)
class Stage:
    """One stage of a recipe: a training run, then optionally a re-test of its best.

    Attributes:
        name: Short name (its directory is ``NN-name``).
        description: One line for reports.
        experiment: Registry name of the experiment it trains (controller, disturbances).
        optimizer: "ga", "cma" or "map-elites".
        generations: Generations after the initial one.
        trials: Trials per genome.
        seconds: Trial length [s].
        population: Population (GA, MAP-Elites batch) or popsize (CMA-ES); None for the
            optimizer's default (`marta.config.resolve`).
        fitness: FF1..FF6; None for the experiment's.
        sigma0: CMA-ES step from the previous pick, in bound-normalised units.
        options: Other optimizer options (e.g. ``{"crossover": "sbx"}``).
        select_top: Re-test this many of the stage's fittest distinct genomes (0: the
            pick is the stage's best.json).
        select_trials: Fresh trials per re-tested genome.
        select_seconds: Their length [s]; None for the stage's.
        select_by: How the re-test ranks: "trials_up" (most trials up, then fitness: for
            robustness) or "fitness" (the re-test's mean fitness: FF5 already weighs
            survival, and a stander that stays up everywhere would otherwise beat a walker
            that falls once).
        max_restarts: Restarts while the pick is not `accepts`-able, at most this many (0:
            none). A restart draws a fresh seed: the first stage's from a fresh random
            population (IPOP-like restarts of a search that found no walker), a later
            stage's from the previous stage's pick or next candidate (`restart_from`). Out
            of restarts, the `nearest` attempt's pick goes on (``attempts.json`` says which).
        restart_min_up: Least fraction of re-test trials the pick must stay up in.
        restart_min_dx_m: Least mean forward distance of the pick's re-test [m].
        restart_min_period_s: Least gait period `T` of the pick [s] (0: any). The thesis's
            FF1 drove its GA to steps of T = 0.1 s; a 0.25 s shuffle that walks a metre
            passes the other two tests, and no later stage lengthened it (RESULTS §21).
        restart_genes: Allowed ranges of some of the pick's genes, e.g.
            ``{"O_knP": (-1.0, -0.3)}`` [rad or s, as the gene]: a pick outside any is
            refused like a shuffle (empty: none asked).
        restart_from: Where a later stage's restart starts: "same" (the previous stage's
            pick again, with a fresh seed) or "next" (restart K from the previous stage's
            K-th re-tested candidate after its pick, in its ranking, among those that meet
            that stage's restart tests, `Stage.meets`; once they run out, the pick again).
            Two walk attempts from seed 4's explore pick settled on its basin's slow step
            (RESULTS §23); its explore re-test's next candidate is another basin. Or
            "first", for the second stage only: restart K trains the first stage again
            from a fresh random population (its next attempts, under its own restart tests)
            and starts from that pick. The basin's speed comes with the first stage's pick,
            and only the second stage's re-test shows it (RESULTS §22, §28).
        learn: Gains the stage learns beside the genome (`Experiment.learn`: the
            walking-balance gains, the waist pitch kp). They start from the previous
            pick's (or the experiment's) values, and later stages keep what was learned.
        scan: Start values to try for some of the learned gains before training, e.g.
            ``{"swing_lift": (0.0, 0.035, 0.07)}``: every combination is walked with the
            previous pick on `scan_trials` common trials, and the fittest (the stage's
            fitness) is the start (``scan.json``). Each name must be in `learn`. Empty: the
            experiment's (or the earlier stages') values are the start.
        scan_trials: Trials per scanned combination (0: the stage's `trials`).
        gains: Values of some gains the stage does not learn, set in its experiment before
            it trains, e.g. ``{"heading": 1.0}``: a learnable gain or a
            `experiments.LEARN_GROUPS` group (every gain in it takes the value). They are
            the stage's own: its re-test, polish, gate and gait file have them, a later
            stage does not (empty: none).
        gate: Walk the stage's pick through the gate, a check of the bar's shape on trials
            of the recipe's own (`gate_settings`); the first gated pick that passes ends
            the recipe, and without one the recipe's gait is the gated pick that passed
            the most items (`chosen_stage`).
        gate_top: How many of the re-test's ranked candidates the gate walks, in ranking
            order, stopping at the first that passes. The stage's pick (the next stage's
            start) is that candidate, else the one with the best `gate_score`, the earlier
            in the ranking on a tie. 1: the re-test's first only. Candidates of one stage
            pass different items (RESULTS §20). For a stage that polishes, the candidates
            are its pick with the polish's choice, then with each other combination that
            passed every item on the polish's trials, in `polish_score` order: two that
            the polish's trials cannot part may differ on fresh ones (RESULTS §29).
        polish: Multipliers to try on some of the pick's learned gains or TFS genes after
            its re-test, e.g. ``{"kd_roll": (1.0, 1.5, 2.0), "T": (1.0, 0.97)}``: every
            combination is walked through the bar's items on trials of the stage's own
            (`polish_settings`: neither the gate's nor the bar's), and the one with the
            best `polish_score` (its weakest item first; the first combination on a tie) is
            the pick's (``polish.json``). Each name must be in `learn` or a gene
            (`control.tfs.GENE_NAMES`; a multiplied gene is clipped into the genome's
            bounds).
            Why: training's few trials per condition cannot see a gain that lifts bump
            survival by 15 points on fresh layouts (RESULTS §20).
        polish_values: Values (not multipliers) to try for gains the stage does not
            learn, crossed with `polish`'s combinations, e.g. ``{"terrain": (0.0, 0.3)}``.
            A name is a learnable gain or a `experiments.LEARN_GROUPS` group (every gain in
            it takes the value). The first combination (multipliers 1, each name's first
            value) is walked first and kept on a tie: with each first value the gains' own
            in the stage's experiment, that is the unchanged pick. A single value sets the
            gains in every combination (e.g. ``{"terrain": (0.3,)}``).
        polish_trials: Trials per bar item of each polished combination.
        polish_search: "grid" (every combination of `polish` and `polish_values`) or
            "coordinate" (the first combination, then one dimension at a time: each of its
            other values with the best so far, whose best goes on; `polish_values`'
            dimensions first, then `polish`'s): 1 + sum(n_i - 1) walks instead of
            prod(n_i), so that five two-valued dimensions cost 6 walks, not 32.
    """

    name: str
    description: str
    experiment: str
    optimizer: str
    generations: int
    trials: int
    seconds: float
    population: int | None = None
    fitness: str | None = None
    sigma0: float | None = None
    options: Mapping[str, Any] = field(default_factory=dict)
    select_top: int = 0
    select_trials: int = 10
    select_seconds: float | None = None
    select_by: str = "trials_up"
    max_restarts: int = 0
    restart_min_up: float = 0.5
    restart_min_dx_m: float = 0.5
    restart_min_period_s: float = 0.0
    restart_genes: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    restart_from: str = "same"
    learn: tuple[str, ...] = ()
    scan: Mapping[str, tuple[float, ...]] = field(default_factory=dict)
    scan_trials: int = 0
    gains: Mapping[str, float] = field(default_factory=dict)
    gate: bool = False
    gate_top: int = 1
    polish: Mapping[str, tuple[float, ...]] = field(default_factory=dict)
    polish_values: Mapping[str, tuple[float, ...]] = field(default_factory=dict)
    polish_trials: int = 10
    polish_search: str = "grid"

    @property
    def polishes(self) -> bool:
        """Whether the stage polishes its pick (`polish` or `polish_values`)."""
        return bool(self.polish or self.polish_values)

    def accepts(self, outcome: StageOutcome) -> bool:
        """Whether a finished attempt's pick is good enough to go on (no restart).

        With restarts allowed, the pick must have stayed up in at least `restart_min_up`
        of its re-test trials (of its own trials without a re-test), walked at least
        `restart_min_dx_m` on average, have a period `T` of at least
        `restart_min_period_s` and genes within `restart_genes`.
        """
        return self.max_restarts == 0 or self.meets(outcome)

    def meets(self, outcome: StageOutcome) -> bool:
        """Whether a pick meets the restart tests: survival, distance, period and genes.

        False without a re-test. Unlike `accepts`, whatever `max_restarts` is: a later
        stage restarting ``from "next"`` asks it of this stage's other candidates.
        """
        return outcome.retest is not None and not self._failed(outcome)

    def _stays_up_and_steps(self, outcome: StageOutcome) -> bool:
        """`accepts`'s survival, period and gene tests (its re-test must exist)."""
        return all(test == "dx" for test, _ in self._failed(outcome))

    def refusal(self, outcome: StageOutcome) -> str:
        """Which restart tests a pick fails, in words ("" when it meets them all)."""
        if outcome.retest is None:
            return "no re-test"
        return "; ".join(why for _, why in self._failed(outcome))

    def _failed(self, outcome: StageOutcome) -> list[tuple[str, str]]:
        """The restart tests a re-tested pick fails: (test, why) pairs, in one place."""
        from marta.control.tfs import GENE_NAMES

        rt = outcome.retest
        assert rt is not None
        genes = dict(zip(GENE_NAMES, outcome.pick, strict=True))
        failed = []
        if rt["trials_up"] < self.restart_min_up * rt["trials"]:
            failed.append(
                ("up", f"up in {rt['trials_up']}/{rt['trials']} < {self.restart_min_up:g}")
            )
        if rt["mean_dx_m"] < self.restart_min_dx_m:
            failed.append(("dx", f"dx {rt['mean_dx_m']:.2f} m < {self.restart_min_dx_m:g} m"))
        if genes["T"] < self.restart_min_period_s:
            failed.append(("T", f"T {genes['T']:.2f} s < {self.restart_min_period_s:g} s"))
        for n, (lo, hi) in self.restart_genes.items():
            if not lo <= genes[n] <= hi:
                failed.append((n, f"{n} {genes[n]:.3f} outside [{lo:g}, {hi:g}]"))
        return failed

    def nearest(self, attempts: Sequence[StageOutcome]) -> int:
        """Which attempt's pick goes on when none was accepted (out of restarts).

        The farthest-walking of those whose re-test met the survival, period and gene tests,
        else the farthest-walking of all: a restart is another draw, not a better one, so
        the last attempt has no claim of its own.
        """

        def key(o: StageOutcome) -> tuple[bool, float]:
            if o.retest is None:
                return (False, -math.inf)
            return (self._stays_up_and_steps(o), float(o.retest["mean_dx_m"]))

        return max(range(len(attempts)), key=lambda k: key(attempts[k]))

    def to_dict(self) -> dict[str, Any]:
        """JSON form (recipe.json)."""
        return {
            "name": self.name,
            "description": self.description,
            "experiment": self.experiment,
            "optimizer": self.optimizer,
            "generations": self.generations,
            "trials": self.trials,
            "seconds": self.seconds,
            "population": self.population,
            "fitness": self.fitness,
            "sigma0": self.sigma0,
            "options": dict(self.options),
            "select_top": self.select_top,
            "select_trials": self.select_trials,
            "select_seconds": self.select_seconds,
            "select_by": self.select_by,
            "max_restarts": self.max_restarts,
            "restart_min_up": self.restart_min_up,
            "restart_min_dx_m": self.restart_min_dx_m,
            "restart_min_period_s": self.restart_min_period_s,
            "restart_genes": {k: list(v) for k, v in self.restart_genes.items()},
            "restart_from": self.restart_from,
            "learn": list(self.learn),
            "scan": {k: list(v) for k, v in self.scan.items()},
            "scan_trials": self.scan_trials,
            **({"gains": dict(self.gains)} if self.gains else {}),  # absent from older files
            "gate": self.gate,
            "gate_top": self.gate_top,
            "polish": {k: list(v) for k, v in self.polish.items()},
            **(
                {"polish_values": {k: list(v) for k, v in self.polish_values.items()}}
                if self.polish_values
                else {}  # absent from the recipe.json files made before it existed
            ),
            "polish_trials": self.polish_trials,
            **({"polish_search": self.polish_search} if self.polish_search != "grid" else {}),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Stage:
        """Inverse of `to_dict` (a recipe.json from before `learn` or `scan` reads as none)."""
        scan = {str(k): tuple(float(x) for x in v) for k, v in (d.get("scan") or {}).items()}
        polish = {str(k): tuple(float(x) for x in v) for k, v in (d.get("polish") or {}).items()}
        pvalues = {str(k): tuple(float(x) for x in v)
                   for k, v in (d.get("polish_values") or {}).items()}  # fmt: skip
        genes = {str(k): (float(v[0]), float(v[1]))
                 for k, v in (d.get("restart_genes") or {}).items()}  # fmt: skip
        gains = {str(k): float(v) for k, v in (d.get("gains") or {}).items()}
        return cls(**{**d, "options": dict(d.get("options") or {}),
                      "learn": tuple(d.get("learn") or ()), "scan": scan,
                      "polish": polish, "polish_values": pvalues,
                      "restart_genes": genes, "gains": gains})  # fmt: skip


@dataclass(frozen=True)
class Recipe:
    """A named sequence of stages.

    Attributes:
        name: Registry name (``--recipe``).
        description: One line for help texts.
        stages: The stages, in order; the first starts from a random population.
        bar: Check the final pick against `marta.robustness.check_bar`.
        bar_trials: Trials per bar item.
        gate_trials: Trials per item of a gated stage's gate (`Stage.gate`).
    """

    name: str
    description: str
    stages: tuple[Stage, ...]
    bar: bool = True
    bar_trials: int = 10
    gate_trials: int = 10

    def to_dict(self) -> dict[str, Any]:
        """JSON form (recipe.json)."""
        return {
            "name": self.name,
            "description": self.description,
            "stages": [s.to_dict() for s in self.stages],
            "bar": self.bar,
            "bar_trials": self.bar_trials,
            "gate_trials": self.gate_trials,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Recipe:
        """Inverse of `to_dict`.

        Raises:
            MartaInputError: a missing or wrongly typed field.
        """
        try:
            stages = tuple(Stage.from_dict(s) for s in d["stages"])
            return cls(
                d["name"], d["description"], stages, bool(d["bar"]), int(d["bar_trials"]),
                int(d.get("gate_trials", 10)),  # a recipe.json from before the gate
            )  # fmt: skip
        except (KeyError, TypeError, ValueError) as e:
            raise MartaInputError(f"recipe: malformed ({e!r})") from None


#: The explore stage of robust-qd (and of quick, make demo's: its demo seed is measured).
_ROBUST_EXPLORE = Stage(
    "explore",
    "MAP-Elites from a uniformly random batch: keeps short-period, small-amplitude "
    "gaits alive beside the standers",
    "ROBUST-B",
    "map-elites",
    generations=24,
    trials=2,
    seconds=20.0,
    population=40,
    select_top=12,
    select_trials=6,
    select_by="fitness",
    max_restarts=4,
    restart_min_dx_m=0.3,
)

#: The explore stage chosen by measurement (RESULTS §12): the thesis's GA found a walker in
#: 3 of 3 seeds within 1000 evaluations, MAP-Elites in 1 of 3.
_GA_EXPLORE = replace(
    _ROBUST_EXPLORE,
    description="the thesis's steady-state GA from a uniformly random population",
    optimizer="ga",
    generations=30,  # 40 + 30 x 32 = 1000 evaluations, as MAP-Elites' 40 x 25
    # Seed 3's GA handed on a 0.25 s shuffle (1.27 m in 20 s, every other candidate a
    # stander); the walk and robust stages kept its period and passed 2 of 6 gate items.
    # Seeds 1 and 2's explore picks had T 0.74 and 0.59 s, the shipped gait 0.60 s.
    # Since RESULTS §35 at least 0.58 s: below it the accepted picks found slow basins (seeds
    # 16, 17 and 19, T 0.51-0.56 s: walk picks of 2.04-2.21 m in 20 s) or, at 0.42 s (seed
    # 20), a fast walk that stood none of its polish's and gate's 20 ms latency trials; the
    # picks that became bar-passing gaits had 0.59-0.65 s (seeds 2, 4 and 6).
    restart_min_period_s=0.58,
    # Bent knees (O_knP <= -0.3 rad, about 17 deg): seed 4's GA handed on a straight-legged
    # walker (O_knP -0.016) whose walk and robust stages walked 2.6-4.0 m in 35 s on the
    # gates' flat floors; restarted on this test, its walk pick walked 6.84 m there (3.13 m
    # in 20 s on its re-test, against 1.42). Seeds 1-3's accepted picks bent them by
    # -0.58 to -0.90 rad, as every shipped gait does (-0.45 to -0.88) (RESULTS §24).
    # And a period of at most 0.7 s: the five accepted explore picks with a longer one (seeds
    # 1, 3, 5, 6, 7: T 0.73-0.84 s) each led to a slow walk pick (1.00-1.96 m in 20 s, under
    # the walk stage's 2.3 m), which cost a whole walk stage to see; the fast basins' picks
    # had 0.59-0.65 s (RESULTS §33). Seeds 2 and 4's attempts meet or fail the tests as before.
    # (Its low end is 0: `restart_min_period_s` already refuses a short one.)
    restart_genes={"O_knP": (-1.0, -0.3), "T": (0.0, 0.7)},
)


#: Recipe robust's fourth stage: the balance gains, swing clearance and floor feed-forward
#: learned with the genome, from a scanned start, under ROBUST-O's varied bump layouts.
_TUNE = Stage(
    "tune",
    "CMA-ES over the genome, its balance and waist gains, the swing foot's "
    "clearance and the floor feed-forward (a genome extension) under ROBUST-O",
    # Five bump layouts, not two: bumps were the item every recipe pick failed on the bar
    # (RESULTS §14, §15). They did not lift bumps either (50-60 %, RESULTS §16): this stage
    # refines the robust stage's genome only locally. Not ROBUST-V (downhill three times):
    # it fixed downhill for seed 2 and lost bumps, latency and speed (RESULTS §19).
    "ROBUST-O",
    "cma",
    # 11 generations here and 4 in harden keep the five stages under an hour on 2 cores
    # (49-50 min, RESULTS §16; §15's 16 and 6 took 63).
    generations=11,
    trials=18,
    seconds=20.0,
    # FF5, not FF7: under FF7 seed 1's picks slowed to 6.25 m in 35 s (under the bar's 7 m)
    # and passed 3 of 6 items, under FF5 5 of 6 (RESULTS §14-§16); the harden stage's
    # re-test by trials up is what guards survival.
    fitness="FF5",
    # Smaller still: over the 18-D vector, 0.02 dropped the mean of ten samples
    # around a ROBUST-D pick from 364 to 73 (0.005: 309; RESULTS §13).
    sigma0=0.008,
    select_top=8,
    select_trials=36,
    # By fitness, not trials up: ranked by trials up, seed 3 picked a stander
    # (RESULTS §13).
    select_by="fitness",
    learn=("all", "swing", "floor"),
    # One starting lift does not suit every genome: ROBUST-N's 0.07 rad and floor gain
    # -0.3 dropped seed 2's generation-0 mean fitness to a third of seed 1's (RESULTS §14),
    # and the scan chose a different start for each seed (RESULTS §15). So the pick walks
    # every combination first, each condition twice, and the fittest is the start; 0 and 0
    # keep the robust stage's gait as it was.
    scan={"swing_lift": (0.0, 0.035, 0.07), "floor_pitch": (0.0, -0.3)},
    scan_trials=36,
    # Not gated: in 64 gates of walk, robust and tune picks over seeds 1-6 (runs of RESULTS
    # §18-§29) none passed (5 of 6 items at best), and each cost 1.2-1.5 minutes of a seed's
    # hour; only the harden stage's polished pick has passed one (RESULTS §30).
    gate=False,
)

#: The tune stage again from its pick, on twice the trials. The tune stage's 8 fittest
#: stayed up in only 19-26 of 30 fresh trials: ranked on one trial per condition, the
#: fittest are the luckiest (RESULTS §14). Twice the trials halve the ranking's variance;
#: a smaller step stays on the tune pick's island.
_HARDEN = replace(
    _TUNE,
    name="harden",
    description="CMA-ES from the tune pick with every ROBUST-O condition walked twice per "
    "genome: against the winner's curse of one trial per condition",
    generations=4,
    trials=36,
    sigma0=0.005,
    select_by="trials_up",
    scan={},  # it goes on from the tune pick's learned values
    # The ankle roll damping, doubled by hand on seeds 1 and 2's harden picks, lifted their
    # bump survival on 20 fresh layouts from 66-69 % to 79-89 % at the same speed; training's
    # five bump trials per genome, two of them with latency (which the extra damping costs),
    # cannot see it (RESULTS §20). So the pick's kd_roll is scaled and walked on the bar's
    # items before the gate. With it the waist pitch kp at 0.3 of its value (about 3.7 ->
    # 1.1): no stage moves it far from Table 7's 3.6, which 20 ms of latency destabilises; on
    # the gates it took seed 4's pick from 80 to 100 % on latency and uphill and seed 1's
    # from 4 to 5 items, and cost seed 2's pick bumps (77 -> 57 %), so the polish chooses
    # it per pick. It replaces the ankle pitch gain x1.5 (RESULTS §20: seed 1's downhill),
    # which no polish since has kept (RESULTS §25). And the terrain adaptation, which no
    # stage learns: at 0.3 it took 100 fresh bump trials from 70 to 97 % (seed 2's polished
    # pick) and from 62 to 97 % (seed 4's), and both gates to 6 of 6, at 0.1 m less in 35 s
    # (RESULTS §26). kd_roll x2 and x2.5, which only bumps asked for, left the grid to keep it
    # at 8 combinations (about 6 of the recipe's minutes). And the heading hold (0 or 1):
    # held straight, seed 4's final gait of RESULTS §26 drifted 0.26 m instead of 1.16, which
    # had failed its gate, and seed 2's pick kept it. Crossed in a grid: walked one dimension
    # at a time, seed 2's polish left it off before trying what needed it. Trained with it on
    # (`Stage.gains`), seed 2's harden stage re-tested slower, less robust candidates, so it
    # is set only here. kd_roll x1.5, which seed 4's latency did not stand (23 of 30 trials up,
    # 30 at x1), and the 6 % shorter period (T x0.94: in seeds 2 and 4's 16-combination
    # polishes, each of its 8 walks stopped early, 7-9 minutes of each polish) left the grid.
    # With this grid seeds 2 and 4's picks pass the whole bar (RESULTS §27).
    # The waist at 0.1 as well: seed 6's fast pick, polished to 0.3, stood 20 ms of latency
    # in 15 of 30 trials and failed its gate; at 0.1, 30 of 30, the gate and the bar 6 of 6.
    # Last in the grid, so the walks before it are the grid's without it. It also won seed
    # 4's polish (more headroom on the polish's trials) and lost bumps on its gate, where
    # the earlier choice passes: so the gate walks the pick with up to three combinations
    # that passed every item on the polish's trials, the polish's choice first (RESULTS §29).
    # Terrain at 0.3 only since RESULTS §30: every polish of seeds 2, 4 and 6 chose it, and
    # the six walks at 0 cost 5.5-7.3 of their 11-15 polish minutes; the other six walk on
    # the same trials as before, so each seed's choice and gate are the same.
    polish={"waist_pitch_kp": (1.0, 0.3, 0.1)},
    polish_values={"terrain": (0.3,), "heading": (0.0, 1.0)},
    gate=True,
    gate_top=3,
)


def _robust(name: str, explore: Stage, description: str) -> Recipe:
    return Recipe(
        name,
        description,
        (
            explore,
            Stage(
                "walk",
                "CMA-ES from the explore pick: longer trials under ROBUST's randomisation, "
                "on the flat floor and three bump layouts",
                # ROBUST-U, not ROBUST-B: bump survival is chosen with the genome's basin,
                # and this is the stage where the genome moves most (RESULTS §17-§18).
                "ROBUST-U",
                "cma",
                generations=40,
                trials=4,
                seconds=20.0,
                # Small: good gaits are narrow islands; at 0.1 every sample of a fragile
                # explore pick fell and the mean drifted off it (RESULTS §12).
                sigma0=0.02,
                select_top=10,
                select_trials=10,
                # A slow pick sends the recipe back to a fresh explore stage: the basin's
                # speed comes with the explore pick, not with this stage's draws (from seed
                # 4's explore pick, two more walk attempts with fresh seeds re-tested 1.15,
                # 1.26 m; RESULTS §23), and only this stage's re-test shows it. The fast
                # seeds' walk picks re-tested 2.65-3.13 m, the slow basins' 1.39-1.96 m
                # (seeds 1, 3, 5; RESULTS §22, §28); no explore re-test parts them.
                max_restarts=2,
                restart_min_dx_m=2.3,
                restart_from="first",
                # Not gated, like robust and tune (see `_TUNE`): the walk pick passed 4 of 6
                # bar items for seed 1 (RESULTS §18), never all.
            ),
            Stage(
                "robust",
                "CMA-ES from the walk pick under ROBUST-O's slopes, five bump layouts, "
                "pushes and latency, with its swing clearance and floor feed-forward",
                # ROBUST-O, not ROBUST-D: the genome still moves here (sigma0 0.02), and
                # tune and harden only refine it (RESULTS §16), so this is where it must
                # see bumps and latency. From seed 1's walk pick, 12 generations under
                # ROBUST-O passed 4 of 6 bar items, 20 under ROBUST-D 1 (RESULTS §16-§17).
                # ROBUST-V (downhill twice more) was measured and not kept (RESULTS §19).
                "ROBUST-O",
                "cma",
                generations=12,
                trials=18,
                seconds=20.0,
                sigma0=0.02,
                select_top=8,
                select_trials=18,
            ),
            _TUNE,
            _HARDEN,
        ),
    )


RECIPES: dict[str, Recipe] = {
    "robust": _robust(
        "robust",
        _GA_EXPLORE,
        "random population -> the thesis's GA, restarted until its pick walks on bent knees -> "
        "CMA-ES walks, both again while the walk pick is slow -> CMA-ES under disturbances -> "
        "CMA-ES with the balance gains, the swing clearance and the floor feed-forward "
        "learned from a scanned start, on five bump layouts (ROBUST-O) -> the same on twice "
        "the trials, the terrain adaptation set, its pick's waist pitch gain and heading hold "
        "polished on the bar's items off the bar, and the polished pick gated -> the bar",
    ),
    "robust-qd": _robust(
        "robust-qd",
        _ROBUST_EXPLORE,
        "robust with MAP-Elites over (T, A_plvP) as its explore stage (the first recipe "
        "measured; RESULTS §12)",
    ),
    "quick": Recipe(
        "quick",
        "what make demo runs (3-5 min on 2 cores): robust-qd's MAP-Elites explore stage (one "
        "restart at most), a short CMA-ES walk stage, no bar",
        (
            replace(_ROBUST_EXPLORE, max_restarts=1),
            Stage(
                "walk",
                "CMA-ES from the explore pick",
                "ROBUST-B",
                "cma",
                generations=10,
                trials=2,
                seconds=20.0,
                sigma0=0.02,
            ),
        ),
        bar=False,
    ),
}


def get_recipe(name: str) -> Recipe:
    """A registered recipe.

    Raises:
        MartaInputError: unknown name (the allowed ones are listed).
    """
    if name not in RECIPES:
        raise MartaInputError(f"recipe = {name!r}; allowed: {', '.join(RECIPES)}")
    return RECIPES[name]


def stage_seed(seed: int, index: int, purpose: int = 0, attempt: int = 0) -> int:
    """The seed of stage `index` (purpose 0: training, 1: selection, 2: scan, 3: gate).

    Drawn from `numpy.random.SeedSequence` over (seed, index, purpose[, attempt]) (a
    restart's attempt number, from 1): independent streams, in [0, 2**63).
    """
    key = [seed, index, purpose] + ([attempt] if attempt else [])
    state = np.random.SeedSequence(key).generate_state(2, np.uint32)
    return int((int(state[0]) << 31) ^ int(state[1])) & (2**63 - 1)


def stage_dir(root: Path, index: int, stage: Stage, attempt: int = 0) -> Path:
    """``DIR/stages/NN-name`` (NN from 01), ``NN-name-rK`` for restart K."""
    suffix = f"-r{attempt}" if attempt else ""
    return root / STAGES / f"{index + 1:02d}-{stage.name}{suffix}"


def stage_config(
    stage: Stage,
    seed: int,
    pick: Sequence[float] | None,
    learned: Mapping[str, float] | None = None,
) -> TrainConfig:
    """The resolved configuration of a stage, started from `pick` (None: at random).

    Args:
        stage: The stage.
        seed: Its training seed.
        pick: The nine genes it starts from (None: a random population).
        learned: Gains learned by earlier stages (`Experiment.learn` names), set in the
            stage's experiment; where the stage learns them too, they are its start.

    Raises:
        MartaInputError: a stage that needs a start has none, or bad stage values.
    """
    if stage.select_by not in ("trials_up", "fitness"):
        raise MartaInputError(
            f"stage {stage.name}: select_by = {stage.select_by!r}; allowed: trials_up, fitness"
        )
    from marta.control.tfs import GENE_NAMES

    for name, rng in stage.restart_genes.items():
        if name not in GENE_NAMES:
            raise MartaInputError(
                f"stage {stage.name}: restart_genes names {name!r}; allowed: "
                f"{', '.join(GENE_NAMES)}"
            )
        if (
            len(rng) != 2
            or not (math.isfinite(rng[0]) and math.isfinite(rng[1]))
            or (rng[0] > rng[1])
        ):
            raise MartaInputError(
                f"stage {stage.name}: restart_genes {name!r} = {list(rng)}; allowed: "
                "[low, high], finite, low <= high"
            )
    if stage.restart_from not in ("same", "next", "first"):
        raise MartaInputError(
            f"stage {stage.name}: restart_from = {stage.restart_from!r}; allowed: same, next, first"
        )
    learn = parse_learn(stage.learn)
    for name, values in stage.scan.items():
        if name not in learn:
            raise MartaInputError(
                f"stage {stage.name}: scan names {name!r}, which it does not learn; "
                f"allowed: {', '.join(learn) or 'none (the stage learns no gain)'}"
            )
        if not values:
            raise MartaInputError(f"stage {stage.name}: scan {name!r} has no values")
    if stage.scan and pick is None:
        raise MartaInputError(f"stage {stage.name}: scan needs a previous stage's pick")
    if stage.scan_trials < 0:
        raise MartaInputError(f"stage {stage.name}: scan_trials = {stage.scan_trials} must be >= 0")
    for name, values in stage.polish.items():
        if name not in learn and name not in GENE_NAMES:
            raise MartaInputError(
                f"stage {stage.name}: polish names {name!r}, which is neither a TFS gene nor "
                f"a gain it learns; allowed: {', '.join([*GENE_NAMES, *learn])}"
            )
        if not values or any(not (math.isfinite(v) and 0.0 < v <= 10.0) for v in values):
            raise MartaInputError(
                f"stage {stage.name}: polish {name!r} = {list(values)}; allowed: one or more "
                "multipliers in (0, 10]"
            )
    pt = stage.polish_trials
    if stage.polishes and (isinstance(pt, bool) or not isinstance(pt, int) or not 1 <= pt <= 1000):
        raise MartaInputError(f"stage {stage.name}: polish_trials = {pt!r}; allowed: 1-1000")
    if stage.polish_search not in ("grid", "coordinate"):
        raise MartaInputError(
            f"stage {stage.name}: polish_search = {stage.polish_search!r}; allowed: grid, "
            "coordinate"
        )
    if stage.polishes and stage.select_top == 0:
        raise MartaInputError(f"stage {stage.name}: polish needs a re-test (select_top >= 1)")
    options = dict(stage.options)
    exp, _ = resolve_experiment(stage.experiment)
    exp = replace(exp.with_learned(learned or {}), learn=learn)
    exp = exp.with_learned(_stage_gains(stage))
    _check_polish_values(stage)
    if pick is not None:
        genome = [float(v) for v in pick]  # `resolve` appends the learned gains
        if stage.optimizer == "cma":
            options |= {"x0": genome, "sigma0": stage.sigma0 if stage.sigma0 else 0.05}
        elif stage.optimizer == "ga":
            options |= {"initial_population": [genome]}
        else:
            raise MartaInputError(f"stage {stage.name}: {stage.optimizer} cannot start from a pick")
    elif stage.sigma0 is not None:
        options |= {"sigma0": stage.sigma0}
    return resolve(
        exp,
        optimizer=stage.optimizer,
        fitness=stage.fitness,
        population=stage.population,
        generations=stage.generations,
        trials=stage.trials,
        seconds=stage.seconds,
        seed=seed,
        optimizer_options=options,
    )


def start_record(recipe: Recipe, seed: int) -> dict[str, Any]:
    """How the first population is drawn (recipe.json and the first stage's config.json)."""
    from marta.control.tfs import GENE_NAMES, LOWER, UPPER

    first = recipe.stages[0]
    bounds = {n: [float(lo), float(hi)] for n, lo, hi in zip(GENE_NAMES, LOWER, UPPER, strict=True)}
    narrowed = {n: [float(v) for v in b] for n, b in (first.options.get("bounds") or {}).items()}
    where = "every gene's bounds (Table 6)"
    if narrowed:  # the stage's optimizer option (`TrainConfig.search_bounds`)
        bounds |= {n: b for n, b in narrowed.items() if n in bounds}
        where = f"Table 6's bounds, narrowed for {', '.join(narrowed)} by the stage's bounds option"
    return {
        "kind": "uniform random",
        "optimizer": first.optimizer,
        "seed": stage_seed(seed, 0),
        "bounds": bounds,
        "note": f"drawn by the optimizer from its seed, uniformly within {where}; no genome "
        "is given (no --init-genome)",
    }


def recipe_doc(recipe: Recipe, seed: int, root: Path) -> dict[str, Any]:
    """The content of a new recipe directory's recipe.json."""
    return {
        "format": RECIPE_FORMAT,
        "recipe": recipe.to_dict(),
        "seed": seed,
        "start": start_record(recipe, seed),
        "stage_seeds": [stage_seed(seed, i) for i in range(len(recipe.stages))],
        "stage_dirs": [
            stage_dir(root, i, st).relative_to(root).as_posix()
            for i, st in enumerate(recipe.stages)
        ],
        "versions": versions(),
        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


# ------------------------------------------------------------------ the directory
def is_recipe_dir(path: str | os.PathLike[str]) -> bool:
    """Whether `path` holds a recipe.json."""
    return (Path(path) / RECIPE).is_file()


def check_replaceable_recipe(path: Path) -> None:
    """Refuse `--force` on anything but a recipe directory (as `runs.check_replaceable`).

    Raises:
        MartaInputError: not a recipe directory, or it holds other files.
    """
    from marta.runs import _is_own_temp, refuse_special

    refuse_special(path)
    allowed = set(RECIPE_FILES) | {LOCK}
    foreign = sorted(n for n in os.listdir(path) if n not in allowed and not _is_own_temp(n))
    doc = read_json_object(path / RECIPE, required=False) if is_recipe_dir(path) else {}
    if foreign or doc.get("format") != RECIPE_FORMAT:
        what = f"it holds {', '.join(foreign[:3])}" if foreign else "it has no recipe.json"
        raise MartaInputError(
            f"--force refuses to delete {path}: it is not a marta recipe directory ({what}); "
            "choose another --out"
        )
    stages = path / STAGES
    if stages.is_dir():
        run_names = set(RUN_FILES) | set(REPORT_FILES) | {LOCK, SELECTION}
        for d in sorted(stages.iterdir()):
            bad = (
                [d.name]
                if d.is_symlink() or not d.is_dir()
                else [n for n in os.listdir(d) if n not in run_names and not _is_own_temp(n)]
            )
            if bad:
                raise MartaInputError(
                    f"--force refuses to delete {path}: {d} holds {', '.join(sorted(bad)[:3])}, "
                    "which a recipe does not write; choose another --out"
                )


@dataclass
class StageOutcome:
    """What one finished stage left: its pick and figures (for status, report and API).

    Attributes:
        index: 0-based stage index.
        name: Stage name.
        path: Its run directory.
        pick: The genome the next stage starts from.
        source: "best.json" or "selection.json".
        evaluations: Genomes it evaluated (training and selection).
        wall_seconds: Its wall time [s] (training and selection).
        best_fitness: Its run's best training fitness.
        retest: The pick's re-test figures (trials up, of, mean dx [m]), if any.
        attempts: Attempts it took (1 + restarts).
        learned: Gains learned up to this stage (`Experiment.learn` names) [rad/rad...].
        gate: Its pick's gate (``gate.json``: bar.json's form, its seed and bump layouts in
            ``settings``, plus its wall time), if the stage is gated.
        polish: The multipliers its polish chose for the pick's gains, and the values it
            chose for `Stage.polish_values`' gains, by name, if it polished.
    """

    index: int
    name: str
    path: Path
    pick: list[float]
    source: str
    evaluations: int
    wall_seconds: float
    best_fitness: float
    retest: dict[str, Any] | None = None
    attempts: int = 1
    learned: dict[str, float] = field(default_factory=dict)
    gate: dict[str, Any] | None = None
    polish: dict[str, float] | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return {
            "attempts": self.attempts,
            "index": self.index,
            "name": self.name,
            "path": str(self.path),
            "pick": self.pick,
            "source": self.source,
            "evaluations": self.evaluations,
            "wall_seconds": self.wall_seconds,
            "best_fitness": self.best_fitness,
            "retest": self.retest,
            "learned": self.learned,
            "gate": self.gate,
            "polish": self.polish,
        }


@dataclass
class RecipeResult:
    """What `run_recipe` returns.

    Attributes:
        path: The recipe directory.
        recipe: The recipe.
        seed: Its seed.
        stages: One outcome per stage.
        best: The content of best.json.
        bar: bar.json's content, if checked.
        wall_seconds: Wall time of this call [s].
        chosen: Index in `stages` of the stage whose pick is best.json (`chosen_stage`).
    """

    path: Path
    recipe: Recipe
    seed: int
    stages: list[StageOutcome]
    best: dict[str, Any]
    bar: dict[str, Any] | None
    wall_seconds: float
    chosen: int = -1

    @property
    def evaluations(self) -> int:
        """Genomes evaluated over every stage (training and selection)."""
        return sum(s.evaluations for s in self.stages)

    def to_dict(self) -> dict[str, Any]:
        """JSON form (``marta train --recipe --json``)."""
        return {
            "path": str(self.path),
            "recipe": self.recipe.name,
            "seed": self.seed,
            "evaluations": self.evaluations,
            "stages": [s.to_dict() for s in self.stages],
            "best": self.best,
            "bar": self.bar,
            "wall_seconds": self.wall_seconds,
            "chosen": self.stages[self.chosen].name if self.stages else None,
        }

    def summary(self) -> str:
        """A few lines for the terminal."""
        lines = [f"recipe {self.recipe.name}, seed {self.seed} -> {self.path}"]
        for s in self.stages:
            rt = s.retest
            extra = (
                f", pick re-tested {rt['trials_up']}/{rt['trials']} up, dx {rt['mean_dx_m']:.2f} m"
                if rt
                else ""
            )
            tries = f" ({s.attempts} attempts)" if s.attempts > 1 else ""
            if s.gate is not None:
                extra += f", gate {s.gate['items_passed']}/{len(s.gate['items'])} items" + (
                    " (PASSED)" if s.gate["passed"] else ""
                )
            lines.append(
                f"  {s.index + 1}. {s.name}{tries}: {s.evaluations} evaluations, "
                f"{s.wall_seconds:.0f} s, best fitness {s.best_fitness:.1f}{extra}"
            )
        if self.stages:
            skipped = len(self.recipe.stages) - len(self.stages)
            lines.append(
                f"  the gait: stage {self.stages[self.chosen].index + 1}'s pick"
                + (f" ({skipped} later stages skipped: the gate passed)" if skipped else "")
            )
        if self.bar is not None:
            lines.append(
                f"  bar: {self.bar['items_passed']}/{len(self.bar['items'])} items"
                + (" (PASSED)" if self.bar["passed"] else "")
            )
        lines.append(f"  best gait: {self.path / BEST}")
        return "\n".join(lines)


Say = Callable[[str], None]


def _selection(
    stage: Stage,
    index: int,
    attempt: int,
    seed: int,
    run_path: Path,
    cfg: TrainConfig,
    execution: Any,
    say: Say,
) -> dict[str, Any]:
    """Re-test the stage's `select_top` fittest distinct genomes on the same fresh trials."""
    from marta.control.tfs import GENE_NAMES
    from marta.evaluation import EvalSpec, make_evaluator

    names = (*GENE_NAMES, *cfg.experiment.learn)  # the search vector's columns
    with (run_path / EVALUATIONS).open(newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["status"] == "ok"]
    rows.sort(key=lambda r: (-float(r["fitness"]), int(r["genome_id"])))
    cands: list[dict[str, Any]] = []
    seen: set[tuple[float, ...]] = set()
    for r in rows:
        g = tuple(float(r[n]) for n in names)
        if g not in seen:
            seen.add(g)
            cands.append({"genome_id": int(r["genome_id"]), "fitness": float(r["fitness"]), "g": g})
        if len(cands) == stage.select_top:
            break
    sel_seed = stage_seed(seed, index, 1, attempt)
    seconds = stage.select_seconds or cfg.seconds
    spec = EvalSpec.make(cfg.experiment, cfg.fitness, stage.select_trials, seconds, sel_seed)
    say(
        f"stage {index + 1} ({stage.name}): re-testing its {len(cands)} fittest genomes on "
        f"{stage.select_trials} fresh {seconds:g} s trials"
    )
    t0 = time.perf_counter()
    with make_evaluator(spec, execution.backend, execution.workers, execution.ray_address) as ev:
        # Genome id 0 for all: every candidate meets the same trials (common random numbers).
        results = ev.evaluate([0] * len(cands), np.array([c["g"] for c in cands]))
    ranking = []
    for c, res in zip(cands, results, strict=True):
        ok = res.status == "ok"
        genes, exp = cfg.experiment.split(c["g"])
        ranking.append(
            {
                "genome_id": c["genome_id"],
                "genome": dict(zip(GENE_NAMES, genes.tolist(), strict=True)),
                **({"learned": exp.learned_values()} if exp.learn else {}),
                "training_fitness": c["fitness"],
                "selection_fitness": float(res.fitness) if ok else None,
                "trials_up": sum(not t["fell"] for t in res.trials) if ok else 0,
                "trials": stage.select_trials,
                "mean_dx_m": float(np.mean([t["dx_m"] for t in res.trials])) if ok else 0.0,
                "mean_time_s": float(np.mean([t["time_s"] for t in res.trials])) if ok else 0.0,
                "status": res.status,
            }
        )

    def fit(t: dict[str, Any]) -> float:
        return t["selection_fitness"] if t["selection_fitness"] is not None else -np.inf

    if stage.select_by == "fitness":
        ranking.sort(key=lambda t: (-fit(t), -t["trials_up"], t["genome_id"]))
    else:
        ranking.sort(key=lambda t: (-t["trials_up"], -fit(t), t["genome_id"]))
    return {
        "seed": sel_seed,
        "trials": stage.select_trials,
        "seconds": seconds,
        "evaluations": len(cands),
        "wall_seconds": time.perf_counter() - t0,
        "ranking": ranking,
    }


def _scan(
    stage: Stage,
    index: int,
    attempt: int,
    seed: int,
    pick: Sequence[float],
    learned: Mapping[str, float] | None,
    execution: Any,
    say: Say,
) -> dict[str, Any]:
    """Walk every combination of `stage.scan`'s start values with `pick` on common trials.

    Returns ``scan.json``'s content: the candidates in grid order with their mean fitness
    (the stage's), trials up and mean dx, and ``chosen``, the fittest (the first on a tie).
    """
    from marta.control.tfs import GENE_NAMES
    from marta.evaluation import EvalSpec, make_evaluator

    cfg = stage_config(stage, stage_seed(seed, index, 0, attempt), pick, learned)
    names = tuple(stage.scan)
    cols = (*GENE_NAMES, *cfg.experiment.learn)
    opts = cfg.optimizer_options  # CMA-ES starts from x0, the GA from one seeded genome
    x0 = [float(v) for v in (opts["x0"] if "x0" in opts else opts["initial_population"][0])]
    grid = list(itertools.product(*(stage.scan[n] for n in names)))
    vectors = []
    for combo in grid:
        v = list(x0)
        for n, value in zip(names, combo, strict=True):
            v[cols.index(n)] = float(value)
        vectors.append(v)
    scan_seed = stage_seed(seed, index, 2, attempt)
    trials = stage.scan_trials or cfg.trials
    spec = EvalSpec.make(cfg.experiment, cfg.fitness, trials, cfg.seconds, scan_seed)
    say(
        f"stage {index + 1} ({stage.name}): scanning {len(grid)} start values of "
        f"{', '.join(names)} on {trials} common {cfg.seconds:g} s trials"
    )
    t0 = time.perf_counter()
    with make_evaluator(spec, execution.backend, execution.workers, execution.ray_address) as ev:
        results = ev.evaluate([0] * len(vectors), np.array(vectors))  # common random numbers
    cands = []
    for combo, res in zip(grid, results, strict=True):
        ok = res.status == "ok"
        cands.append(
            {
                "values": dict(zip(names, (float(c) for c in combo), strict=True)),
                "fitness": float(res.fitness) if ok else None,
                "trials_up": sum(not t["fell"] for t in res.trials) if ok else 0,
                "mean_dx_m": float(np.mean([t["dx_m"] for t in res.trials])) if ok else 0.0,
                "status": res.status,
            }
        )
    best = max(
        range(len(cands)),
        key=lambda k: (cands[k]["fitness"] if cands[k]["fitness"] is not None else -np.inf, -k),
    )
    return {
        "seed": scan_seed,
        "trials": trials,
        "seconds": cfg.seconds,
        "fitness_name": cfg.fitness,
        "evaluations": len(cands),
        "wall_seconds": time.perf_counter() - t0,
        "candidates": cands,
        "chosen": cands[best]["values"],
    }


def _scan_cost(path: Path) -> tuple[int, float]:
    """Evaluations and wall time [s] of a stage attempt's scan (0, 0.0 without one)."""
    if not (path / SCAN).is_file():
        return 0, 0.0
    doc = read_json_object(path / SCAN)
    return int(doc["evaluations"]), float(doc["wall_seconds"])


def _write_status(root: Path, state: str, stage: int) -> None:
    atomic_write_json(root / STATUS, {"state": state, "stage": stage, "pid": os.getpid()})


def _outcome(
    index: int, stage: Stage, path: Path, carried: Mapping[str, float] | None = None
) -> StageOutcome:
    """A finished attempt's outcome; `carried`: gains earlier stages learned."""
    from marta.control.tfs import GENE_NAMES
    from marta.rundir import RunDir

    run = RunDir.read(path)
    scan_evals, scan_wall = _scan_cost(path)
    evals = int(run.n_evaluations or 0) + scan_evals
    walls = run.history.get("wall_seconds")
    wall = (float(walls[-1]) if walls is not None and len(walls) else 0.0) + scan_wall
    best_fit = float(run.best.get("fitness", float("nan")))
    sel_file = path / SELECTION
    if stage.select_top > 0 and sel_file.is_file():
        sel = read_json_object(sel_file)
        # The re-test's first is the pick: its genome, figures and learned gains.
        stub = StageOutcome(index, stage.name, path, [], SELECTION,
                            evals + int(sel["evaluations"]),
                            wall + float(sel["wall_seconds"]), best_fit)  # fmt: skip
        return _as_candidate(stub, sel["ranking"][0], carried)
    genome = run.best["genome"]
    return StageOutcome(
        index, stage.name, path, [float(genome[n]) for n in GENE_NAMES], BEST, evals, wall,
        best_fit, learned={**(carried or {}), **run.best.get("learned", {})},
    )  # fmt: skip


def _as_candidate(
    o: StageOutcome, entry: Mapping[str, Any], carried: Mapping[str, float] | None
) -> StageOutcome:
    """`o` with another of its re-test's candidates as its pick; its cost stays the stage's.

    `entry` is a ``selection.json`` ranking entry.
    """
    from marta.control.tfs import GENE_NAMES

    return replace(
        o,
        pick=[float(entry["genome"][n]) for n in GENE_NAMES],
        retest={k: entry[k] for k in ("trials_up", "trials", "mean_dx_m", "mean_time_s")},
        learned={**(carried or {}), **entry.get("learned", {})},
    )


def _gated(
    o: StageOutcome, gate: dict[str, Any], carried: Mapping[str, float] | None
) -> StageOutcome:
    """`o` with its gate, and the gate's chosen candidate (``gate.json: candidate``) as pick."""
    rank = int(gate.get("candidate", 0))  # a gate.json from before gate_top: the first
    if rank:
        o = _as_candidate(o, read_json_object(o.path / SELECTION)["ranking"][rank], carried)
    return replace(o, gate=gate)


def _stage_done(stage: Stage, path: Path) -> bool:
    status = read_json_object(path / STATUS, required=False) if (path / STATUS).is_file() else {}
    if status.get("state") != "complete":
        return False
    return stage.select_top == 0 or (path / SELECTION).is_file()


def gate_settings(seed: int) -> tuple[int, tuple[int, ...]]:
    """The gate's trial seed and bump layouts for a recipe seed.

    One set per recipe, the same for every stage, so that the stages' picks are compared on
    the same trials (common random numbers). None is the bar's: the trial seed is drawn like
    a stage's (`stage_seed`), the layouts from `GATE_LAYOUTS`.
    """
    n, k = len(GATE_LAYOUTS), GATE_LAYOUTS_PER_SEED
    layouts = tuple(GATE_LAYOUTS[(k * seed + i) % n] for i in range(k))
    return stage_seed(seed, 0, 3), layouts


def _walk_bar(
    recipe: Recipe,
    seed: int,
    outcomes: list[StageOutcome],
    root: Path,
    out: Path,
    trials: int,
    settings: tuple[int, tuple[int, ...]],
    walk: _Walk,
    label: str = "",
    stop_below: float | None = None,
) -> dict[str, Any]:
    """The bar's items walked by the last of `outcomes`' picks into ``out`` (a folder).

    ``out.json`` beside it keeps the result (bar.json's form plus ``wall_seconds``) as soon
    as it is walked, and is read back instead of walking again: a gate's candidate or a
    polish's combination, resumed. `stop_below`: `check_bar`'s.
    """
    from marta.gait import gait_from_dict
    from marta.robustness import check_bar

    done = out.with_suffix(".json")
    if done.is_file():
        return read_json_object(done)
    gait = gait_from_dict(pick_gait(recipe, seed, outcomes, root), str(outcomes[-1].path))
    res = check_bar(
        gait,
        out_dir=out,
        trials=trials,
        seed=settings[0],
        workers=walk.execution.workers,
        progress=walk.progress,
        bump_layouts=settings[1],
        stop_below=stop_below,
    )
    walk.say(f"{label}{res.summary()}")
    doc = {**res.to_dict(), "wall_seconds": res.wall_s}
    atomic_write_json(done, doc)
    return doc


def polish_settings(seed: int, index: int) -> tuple[int, tuple[int, ...]]:
    """The trial seed and bump layouts a stage's polish walks on (`Stage.polish`).

    Neither the gate's nor the bar's, so that the gate still judges the polished pick on
    trials it was not chosen on: the seed is drawn like a stage's (`stage_seed(seed, index,
    4)`), three layouts from `POLISH_LAYOUTS`.
    """
    n, k = len(POLISH_LAYOUTS), GATE_LAYOUTS_PER_SEED
    layouts = tuple(POLISH_LAYOUTS[(k * seed + index + i) % n] for i in range(k))
    return stage_seed(seed, index, 4), layouts


def _gain_group(stage: Stage, field_name: str, name: str) -> tuple[tuple[str, ...], float, float]:
    """The gains a `Stage.gains` or `Stage.polish_values` name stands for, and their bounds.

    The bounds are the narrowest common range of the members' (`experiments.LEARNABLE`).

    Raises:
        MartaInputError: neither a learnable gain nor a group (the allowed names listed).
    """
    from marta.experiments import LEARN_GROUPS, LEARNABLE

    try:
        members = parse_learn((name,))
        if not members:  # parse_learn skips an empty name
            raise MartaInputError(name)
    except MartaInputError:
        raise MartaInputError(
            f"stage {stage.name}: {field_name} names {name!r}; allowed: "
            f"{', '.join([*LEARN_GROUPS, *LEARNABLE])}"
        ) from None
    lo = max(LEARNABLE[m][0] for m in members)
    hi = min(LEARNABLE[m][1] for m in members)
    return members, lo, hi


def _stage_gains(stage: Stage) -> dict[str, float]:
    """`stage.gains` by gain name (groups expanded).

    Raises:
        MartaInputError: an unknown name, a value out of its bounds, or a gain the stage
            learns or polishes.
    """
    out: dict[str, float] = {}
    polished: set[str] = set()
    for pname in stage.polish_values:  # a bad name is `_check_polish_values`' to name
        with contextlib.suppress(MartaInputError):
            polished |= set(parse_learn((pname,)))
    for name, value in stage.gains.items():
        members, lo, hi = _gain_group(stage, "gains", name)
        if any(m in parse_learn(stage.learn) or m in stage.polish or m in polished
               for m in members):  # fmt: skip
            raise MartaInputError(
                f"stage {stage.name}: gains names {name!r}, which it learns or polishes"
            )
        if isinstance(value, bool) or not (math.isfinite(value) and lo <= value <= hi):
            raise MartaInputError(
                f"stage {stage.name}: gains {name!r} = {value!r}; allowed: [{lo:g}, {hi:g}]"
            )
        out |= {m: float(value) for m in members}
    return out


def _check_polish_values(stage: Stage) -> None:
    """Raise MartaInputError unless `stage.polish_values` names gains it can set, in bounds."""
    for name, values in stage.polish_values.items():
        members, lo, hi = _gain_group(stage, "polish_values", name)
        if any(m in stage.learn or m in stage.polish for m in members):
            raise MartaInputError(
                f"stage {stage.name}: polish_values names {name!r}, which it learns; "
                "polish multiplies a learned gain instead"
            )
        if not values or any(not (math.isfinite(v) and lo <= v <= hi) for v in values):
            raise MartaInputError(
                f"stage {stage.name}: polish_values {name!r} = {list(values)}; allowed: one or "
                f"more values in [{lo:g}, {hi:g}]"
            )


def _polish_values(stage: Stage, combo: Sequence[float]) -> dict[str, float]:
    """The gain values one combination of `stage.polish_values` sets (groups expanded)."""
    out: dict[str, float] = {}
    for name, v in zip(stage.polish_values, combo, strict=True):
        out |= {m: float(v) for m in parse_learn((name,))}
    return out


def _polish(
    recipe: Recipe, seed: int, outcomes: list[StageOutcome], root: Path, walk: _Walk
) -> dict[str, Any]:
    """Walk the last outcome's pick with combinations of the stage's polish.

    The combinations are of `Stage.polish`'s multipliers and `Stage.polish_values`' values:
    all of them, or one dimension at a time (`Stage.polish_search`). Returns
    ``polish.json``'s content (read back if it exists): the trial seed, layouts and trials,
    each walked combination's multipliers, gain values, gene values (``genes``, when a gene
    is polished), set values (``set``), bar items passed, weakest and mean margins
    (`polish_score`) and wall time, and `chosen`, the best by `polish_score` (the earliest
    walked, the first combination first, on a tie). Each combination's result
    is kept as it finishes (``polish/vNN.json``), so a resumed polish walks only the rest.

    A combination's walk stops as soon as one of its items is certainly weaker than the
    best walked combination's weakest (`check_bar`'s `stop_below`): it cannot be chosen,
    so the choice is the same as with every combination walked to the end. Its row says
    ``pruned``. Seed 3's polish, where the unchanged gains' flat floor (0.72 of 7 m) was
    the best weakest item and every other combination walked it shorter, spent 6.2 of its
    7.1 minutes on such walks (RESULTS §21).
    """
    from marta.control.tfs import GENE_NAMES

    o = outcomes[-1]
    if (o.path / POLISH).is_file():
        return read_json_object(o.path / POLISH)
    st = recipe.stages[o.index]
    names, set_names = list(st.polish), list(st.polish_values)
    grid = [*(st.polish[n] for n in names), *(st.polish_values[n] for n in set_names)]
    # The first combination first, so that a tie keeps it: multipliers 1, each set gain at
    # its first value (the pick unchanged, where that value is the experiment's own).
    first = (1.0,) * len(names) + tuple(st.polish_values[n][0] for n in set_names)
    coordinate = st.polish_search == "coordinate"
    if coordinate:
        # The set gains' dimensions first, then the multipliers', each in its mapping's order.
        order = [*range(len(names), len(grid)), *range(len(names))]
        count = 1 + sum(len(set(grid[d]) - {first[d]}) for d in order)
    else:
        combos = [first] + [c for c in itertools.product(*grid) if c != first]
        count = len(combos)
    pseed, layouts = polish_settings(seed, o.index)
    walk.say(
        f"stage {o.index + 1} ({o.name}): polishing {', '.join(names + set_names)} of its "
        f"pick, {count} combinations{' one dimension at a time' if coordinate else ''} through "
        f"the bar's items, {st.polish_trials} trials each (seed {pseed}, bump layouts "
        f"{', '.join(map(str, layouts))})"
    )
    rows: list[dict[str, Any]] = []
    best: float | None = None  # the walked combinations' best weakest margin

    def chosen() -> int:  # the best walked combination, the earliest on a tie
        walked = [v for v, r in enumerate(rows) if not r.get("pruned")]
        return max(walked, key=lambda v: _polish_rank(rows, v))

    def polish_walk(combo: tuple[float, ...]) -> None:
        nonlocal best
        v = len(rows)
        mult, sets = combo[: len(names)], combo[len(names) :]
        multipliers = dict(zip(names, mult, strict=True))
        values = {n: o.learned[n] * m for n, m in multipliers.items() if n not in GENE_NAMES}
        values |= _polish_values(st, sets)
        genes = _polish_genes(o.pick, multipliers)
        cand = replace(o, learned={**o.learned, **values}, pick=_with_genes(o.pick, genes))
        chosen_set = dict(zip(set_names, sets, strict=True))
        label = ", ".join([*(f"{n} x{m:g}" for n, m in multipliers.items()),
                           *(f"{n} {x:g}" for n, x in chosen_set.items())]) + ": "  # fmt: skip
        doc = _walk_bar(recipe, seed, [*outcomes[:-1], cand], root,
                        o.path / POLISH_DIR / f"v{v:02d}", st.polish_trials,
                        (pseed, layouts), walk, label, stop_below=best)  # fmt: skip
        row: dict[str, Any] = {"multipliers": multipliers, "values": values}
        if genes:
            row["genes"] = genes
        if chosen_set:
            row["set"] = chosen_set
        if doc.get("stopped_below") is not None:
            row |= {"pruned": True, "weakest_below": doc["stopped_below"]}
        else:
            weakest, items, margin = polish_score(doc)
            row |= {"items_passed": items, "passed": doc["passed"], "weakest": weakest,
                    "mean_margin": margin}  # fmt: skip
            best = weakest if best is None else max(best, weakest)
        rows.append(row | {"wall_seconds": float(doc["wall_seconds"])})
        combos_walked.append(combo)

    combos_walked: list[tuple[float, ...]] = []
    if coordinate:
        # From the first combination, each dimension's other values in turn; the best so far
        # goes on to the next dimension (a result walked is read back on resume, so the
        # same path is taken again).
        polish_walk(first)
        for d in order:
            here = combos_walked[chosen()]
            for x in dict.fromkeys(grid[d]):
                if x != here[d]:
                    polish_walk((*here[:d], x, *here[d + 1 :]))
    else:
        for combo in combos:
            polish_walk(combo)
    chosen_v = chosen()
    polish = {
        "seed": pseed,
        "bump_layouts": list(layouts),
        "trials": st.polish_trials,
        "combinations": rows,
        "chosen": chosen_v,
        "wall_seconds": sum(r["wall_seconds"] for r in rows),
    }
    walk.say(
        f"stage {o.index + 1} ({o.name}): polish chose "
        f"{rows[chosen_v]['multipliers'] | rows[chosen_v].get('set', {})}"
    )
    atomic_write_json(o.path / POLISH, polish)
    return polish


def _polish_genes(pick: Sequence[float], multipliers: Mapping[str, float]) -> dict[str, float]:
    """The TFS genes `multipliers` scale, by name.

    Each is the pick's gene times its multiplier, clipped into the genome's bounds
    (`control.tfs.LOWER`, `UPPER`).
    """
    from marta.control.tfs import GENE_NAMES, LOWER, UPPER

    out = {}
    for n, m in multipliers.items():
        if n in GENE_NAMES:
            i = GENE_NAMES.index(n)
            out[n] = float(min(max(pick[i] * m, LOWER[i]), UPPER[i]))
    return out


def _with_genes(pick: Sequence[float], genes: Mapping[str, float]) -> list[float]:
    """`pick` with some genes set, by name."""
    from marta.control.tfs import GENE_NAMES

    return [float(genes.get(n, x)) for n, x in zip(GENE_NAMES, pick, strict=True)]


def _polished(o: StageOutcome, polish: Mapping[str, Any]) -> StageOutcome:
    """`o` with the gains and genes its polish chose (its cost, like the gate's, is in its file)."""
    row = polish["combinations"][int(polish["chosen"])]
    chosen = {**row["multipliers"], **row.get("set", {})}
    return replace(o, learned={**o.learned, **row["values"]},
                   pick=_with_genes(o.pick, row.get("genes", {})), polish=chosen)  # fmt: skip


def polish_score(doc: Mapping[str, Any]) -> tuple[float, int, float]:
    """How a polish ranks its combinations: the weakest item, items passed, the mean margin.

    An item's normalised margin is `robustness.item_margin`: its survival over
    `SURVIVAL_BAR`, the flat floor's the least of its fraction up, its distance over the
    bar's and its allowed drift over its drift. The weakest is the least of them, at most
    1. Items passed first would let a knife-edge item decide: seed 2's harden pick walked
    the flat floor's 7.00 m unchanged and 6.96-6.98 m with kd_roll doubled, whose bumps
    rose from 60 % to 73-80 % (RESULTS §20). The mean is over the uncapped margins, so
    that among combinations whose items all clear the bar the one with the most headroom
    is kept, speed included: seed 2's pick passed its gate at 7.01 m and walked 6.95 m on
    the bar (RESULTS §26).
    """
    from marta.robustness import item_margin

    margins = [item_margin(i) for i in doc["items"]]
    weakest = min([1.0, *margins])
    return weakest, int(doc["items_passed"]), float(np.mean(margins)) if margins else 0.0


def gate_score(gate: Mapping[str, Any]) -> tuple[int, float]:
    """How near a gate came to passing: items passed, then the mean margin over the items.

    An item's margin is its worst variant's survival, the flat floor's the lesser of its
    fraction of trials up and its distance over the bar's, both at most 1.
    """
    from marta.robustness import BAR_FLAT_DX_M

    margins = []
    for item in gate["items"]:
        if "survival" in item:
            margins.append(float(item["survival"] or 0.0))
        else:
            up = item["trials_up"] / item["trials"]
            margins.append(min(1.0, up, item["mean_dx_m"] / BAR_FLAT_DX_M))
    return int(gate["items_passed"]), float(np.mean(margins)) if margins else 0.0


def chosen_stage(outcomes: Sequence[StageOutcome]) -> int:
    """The index of the stage whose pick is the recipe's gait.

    The first gated stage whose pick passed its gate; else the gated pick with the best
    `gate_score` (the later stage on a tie: it trained longer); with no gated stage, the
    last. A later stage can lose what an earlier pick had (RESULTS §18: seed 1's bumps went
    from 90 % after the walk stage to 40 % after the robust stage).
    """
    gated = [k for k, o in enumerate(outcomes) if o.gate is not None]
    if not gated:
        return len(outcomes) - 1
    for k in gated:
        if outcomes[k].gate["passed"]:  # type: ignore[index]
            return k
    return max(gated, key=lambda k: (*gate_score(outcomes[k].gate), k))  # type: ignore[arg-type]


def _polish_rank(rows: Sequence[Mapping[str, Any]], v: int) -> tuple[float, ...]:
    """How walked polish combination `v` ranks: `polish_score`, the earlier walked on a tie."""
    r = rows[v]
    return (r["weakest"], r["items_passed"], r["mean_margin"], -v)


def _polish_candidates(
    base: StageOutcome, polish: Mapping[str, Any], top: int
) -> list[tuple[int, StageOutcome]]:
    """The gate's candidates of a polished stage: (combination index, the pick with it).

    The polish's choice first, then every other walked combination that passed every item
    on the polish's trials, best `polish_score` first (the earlier walked on a tie), at most
    `top` in all. `base` is the stage's outcome before its polish.
    """
    rows, chosen = polish["combinations"], int(polish["chosen"])
    others = [v for v, r in enumerate(rows) if v != chosen and not r.get("pruned") and r["passed"]]
    others.sort(key=lambda v: _polish_rank(rows, v), reverse=True)
    return [(v, _polished(base, {**polish, "chosen": v})) for v in [chosen, *others][:top]]


def _gate(
    recipe: Recipe,
    seed: int,
    outcomes: list[StageOutcome],
    root: Path,
    walk: _Walk,
    carried: Mapping[str, float] | None = None,
    polished: Sequence[tuple[int, StageOutcome]] | None = None,
) -> dict[str, Any]:
    """Walk the last outcome's candidates through the gate, or read the gate it already had.

    The re-test's first `Stage.gate_top` candidates, in ranking order, until one passes;
    each candidate's gate is kept (``gate/cNN.json``) as it finishes, so a resumed gate
    walks only the rest. ``gate.json`` is the chosen candidate's (`Stage.gate_top`), its
    wall time every walked candidate's, with ``candidate`` (its rank) and ``candidates``
    (each walked one's figures). With `polished` (`_polish_candidates`), those are the
    candidates instead, all of the re-test's first (``candidate`` 0), and ``gate.json``
    also names the combination kept (``polish_choice``).
    """
    o = outcomes[-1]
    if (o.path / GATE).is_file():
        return read_json_object(o.path / GATE)
    st = recipe.stages[o.index]
    sel = o.path / SELECTION
    ranking = read_json_object(sel)["ranking"] if o.source == SELECTION and sel.is_file() else []
    n = len(polished) if polished else max(1, min(st.gate_top, len(ranking)))
    gate_seed, layouts = gate_settings(seed)
    which = f"its {n} best re-tested candidates in turn" if n > 1 else "its pick"
    if polished and n > 1:
        which = f"its pick with the {n} best polished combinations in turn"
    walk.say(
        f"stage {o.index + 1} ({o.name}): the gate for {which}, {recipe.gate_trials} trials "
        f"per bar item (seed {gate_seed}, bump layouts {', '.join(map(str, layouts))}; not "
        "the bar's)"
    )
    docs: list[dict[str, Any]] = []
    for r in range(n):
        if polished:
            cand = polished[r][1]
        else:
            cand = _as_candidate(o, ranking[r], carried) if r else o
        label = f"candidate {r + 1}/{n}: " if n > 1 else ""
        doc = _walk_bar(recipe, seed, [*outcomes[:-1], cand], root,
                        o.path / GATE_DIR / f"c{r:02d}", recipe.gate_trials,
                        (gate_seed, layouts), walk, label)  # fmt: skip
        docs.append(doc)
        if doc["passed"]:
            break
    # The first that passed (the walk stopped there), else the nearest, earlier on a tie.
    best = max(range(len(docs)), key=lambda r: (*gate_score(docs[r]), -r))
    gate = {
        **docs[best],
        "wall_seconds": sum(float(d["wall_seconds"]) for d in docs),
        "candidate": 0 if polished else best,
        "candidates": [
            {
                "rank": 0 if polished else r,
                "genome_id": ranking[0 if polished else r]["genome_id"] if ranking else None,
                **({"combination": polished[r][0]} if polished else {}),
                "items_passed": d["items_passed"],
                "passed": d["passed"],
                "mean_margin": gate_score(d)[1],
                "wall_seconds": d["wall_seconds"],
            }
            for r, d in enumerate(docs)
        ],
    }
    if polished:
        gate["polish_choice"] = polished[best][0]
    if n > 1:
        walk.say(f"stage {o.index + 1} ({o.name}): the gate chose candidate {best + 1} of {n}")
    atomic_write_json(o.path / GATE, gate)
    return gate


def pick_gait(
    recipe: Recipe,
    seed: int,
    outcomes: list[StageOutcome],
    root: Path,
    chosen: int = -1,
) -> dict[str, Any]:
    """A gait file (best.json's form) of one of `outcomes`' picks (the last), with provenance.

    `run_recipe` writes it for the chosen stage (`chosen_stage`) as ``best.json``;
    `stage_outcomes` with it gives the gait a recipe had after any of its stages
    (`scripts/recipe_bar_curve.py`).
    """
    from marta.control.tfs import GENE_NAMES

    last = outcomes[chosen]
    cfg = TrainConfig.from_dict(read_json_object(last.path / CONFIG))
    return {
        "format": GAIT_FORMAT,
        "genome": dict(zip(GENE_NAMES, last.pick, strict=True)),
        "experiment": cfg.experiment.with_learned(last.learned).to_dict(),
        **({"learned": last.learned} if last.learned else {}),
        "fitness_name": cfg.fitness,
        "retest": last.retest,
        "provenance": {
            "recipe": recipe.name,
            "seed": seed,
            "commands": [f"marta train --recipe {recipe.name} --seed {seed} --out {root}"],
            "start": "uniform random population (recipe.json: start)",
            "stages": [
                {
                    "name": o.name,
                    "dir": str(o.path.relative_to(root)),
                    "pick": o.source,
                    "evaluations": o.evaluations,
                    **(
                        {
                            "gate_items_passed": o.gate["items_passed"],
                            "gate_passed": o.gate["passed"],
                        }
                        if o.gate is not None
                        else {}
                    ),
                    **({"polish": o.polish} if o.polish else {}),
                }
                for o in outcomes
            ],
            "chosen": last.name,
        },
    }


@dataclass(frozen=True)
class _Walk:
    """What `_stages` needs to run a recipe's missing steps, not only read its finished ones."""

    execution: Any
    progress: bool
    say: Say
    running: Callable[[int], None]  # called as each stage starts (the status file)


def _attempt(
    recipe: Recipe,
    i: int,
    attempt: int,
    seed: int,
    root: Path,
    walk: _Walk | None,
    start: StageOutcome | None,
    rank: int = 0,
) -> StageOutcome | None:
    """Attempt `attempt` of stage `i` from `start` (None: at random), trained if missing.

    None when it has not finished and `walk` is None (read-only).
    """
    st = recipe.stages[i]
    pick = start.pick if start is not None else None
    carried = start.learned if start is not None else {}
    path = stage_dir(root, i, st, attempt)
    if not _stage_done(st, path):
        if walk is None:
            return None
        _train_stage(recipe, i, st, attempt, seed, pick, path, walk, carried, rank)
    return _outcome(i, st, path, carried)


def _attempt_set(
    recipe: Recipe,
    i: int,
    seed: int,
    root: Path,
    walk: _Walk | None,
    start_of: Callable[[int], tuple[int, StageOutcome | None] | None],
    restart_line: Callable[[int], str],
    first: int = 0,
) -> tuple[list[StageOutcome], list[int | None], int] | None:
    """Stage `i`'s attempts from attempt `first` on, until one is accepted or restarts run out.

    Each is trained if missing (`_attempt`); a refused one is restarted while
    `Stage.max_restarts` allows, and once they are spent the `Stage.nearest` goes on.

    Args:
        recipe: The recipe.
        i: The stage's index.
        seed: The recipe's seed.
        root: The recipe directory.
        walk: How to train a missing attempt; None: read-only.
        start_of: Attempt n's (n counted from `first`) start and its rank in the previous
            stage's re-test ((0, None): a random population); None when that start is not
            there yet and `walk` is None.
        restart_line: What the refusal line says after "restart " for the restart after
            attempt n.
        first: The first attempt's number (its directory's ``-rN``).

    Returns:
        The attempts, each one's start rank (None: from random) and the index of the one
        that goes on; None when one has not finished and `walk` is None (read-only).
    """
    st = recipe.stages[i]
    attempts: list[StageOutcome] = []
    ranks: list[int | None] = []
    for n in range(st.max_restarts + 1):
        got = start_of(n)
        if got is None:
            return None
        rank, start = got
        o = _attempt(recipe, i, first + n, seed, root, walk, start, rank)
        if o is None:
            return None
        attempts.append(o)
        ranks.append(None if start is None else rank)
        if st.accepts(o):
            return attempts, ranks, n
        if walk is not None and n < st.max_restarts:
            walk.say(
                f"stage {i + 1} ({st.name}): its pick is refused ({st.refusal(o)}; re-test "
                f"{_retest_line(o)}); restart {restart_line(n)}"
            )
    chosen = st.nearest(attempts)
    if walk is not None and chosen != len(attempts) - 1:
        of = f" of {len(attempts)}" if i else ""
        walk.say(f"stage {i + 1} ({st.name}): out of restarts; attempt {first + chosen + 1}"
                 f"{of} came nearest and goes on")  # fmt: skip
    return attempts, ranks, chosen


def _first_attempts(
    recipe: Recipe, seed: int, root: Path, walk: _Walk | None, first: int = 0
) -> tuple[list[StageOutcome], int] | None:
    """The first stage's attempts from attempt `first` on, each from a fresh random population.

    Until one is accepted (`Stage.accepts`) or `Stage.max_restarts` restarts are spent, then
    the `Stage.nearest`. Returns the attempts and the index of the one that goes on, or
    None when one has not finished and `walk` is None. `first` > 0: a later stage restarting
    ``from "first"`` asked for another pick (`_lineages`).
    """
    most = recipe.stages[0].max_restarts

    def line(n: int) -> str:
        count = f"{n + 1}/{most}"
        if first:
            count = f"{first + n + 1} ({count} since stage 2 sent it back)"
        return f"{count} from a fresh random population with a fresh seed"

    got = _attempt_set(recipe, 0, seed, root, walk, lambda n: (0, None), line, first)
    return None if got is None else (got[0], got[2])


def _lineages(
    recipe: Recipe,
    seed: int,
    root: Path,
    walk: _Walk | None,
    firsts: list[tuple[list[StageOutcome], int]],
) -> tuple[list[StageOutcome], int] | None:
    """The second stage's attempts when it restarts ``from "first"`` (`Stage.restart_from`).

    Attempt K starts from the pick of the first stage's K-th set of attempts (`firsts`,
    one set per attempt, appended here as they are trained): a refused pick sends the
    recipe back to a fresh random population. Returns the attempts (attempt K from
    ``firsts[K]``) and the index of the one that goes on; None while unfinished and
    read-only.
    """
    most = recipe.stages[1].max_restarts

    def start_of(k: int) -> tuple[int, StageOutcome] | None:
        if k == len(firsts):
            if walk is not None:
                walk.running(0)
            got = _first_attempts(recipe, seed, root, walk, sum(len(a) for a, _ in firsts))
            if got is None:
                return None
            firsts.append(got)
            if walk is not None:
                walk.running(1)
        ex, chosen_ex = firsts[k]
        return 0, ex[chosen_ex]

    def line(k: int) -> str:
        return (
            f"{k + 1}/{most}: stage 1 again from a fresh random population, then this stage "
            "from its pick"
        )

    got = _attempt_set(recipe, 1, seed, root, walk, start_of, line)
    return None if got is None else (got[0], got[2])


def _first_outcome(firsts: Sequence[tuple[list[StageOutcome], int]], k: int) -> StageOutcome:
    """The first stage's outcome when its `k`-th set of attempts goes on.

    That set's pick; the cost (and count) of every set's attempts.
    """
    every = [a for ex, _ in firsts for a in ex]
    ex, chosen = firsts[k]
    return replace(
        ex[chosen],
        evaluations=sum(a.evaluations for a in every),
        wall_seconds=sum(a.wall_seconds for a in every),
        attempts=len(every),
    )


def _stages(recipe: Recipe, seed: int, root: Path, walk: _Walk | None) -> list[StageOutcome]:
    """Each stage's outcome, in order: its accepted attempt, then its polish and gate.

    With `walk` None, read-only (`stage_outcomes`): it stops at the first step that has not
    finished. With `walk`, each missing step is run (`run_recipe`): a stage's attempts
    (restarting while `Stage.accepts` refuses the pick), its polish, its gate; a passed gate
    ends the recipe there. One loop for both, so a resumed recipe reads back exactly what
    an uninterrupted one went on from.
    """
    outcomes: list[StageOutcome] = []
    firsts: list[tuple[list[StageOutcome], int]] = []  # the first stage's sets of attempts
    for i, st in enumerate(recipe.stages):
        if walk is not None:
            walk.running(i)
        starts = _starts(recipe, i, outcomes)
        # Each attempt's start: its rank in the previous stage's re-test (None: at random).
        ranks: list[int | None] = []
        start_dirs: list[str] | None = None  # the first stage's attempt each started from
        if i == 0:
            got = _first_attempts(recipe, seed, root, walk)
            if got is None:
                break
            firsts.append(got)
            attempts, chosen = got
            ranks = [None] * len(attempts)
        elif i == 1 and st.restart_from == "first":
            back = _lineages(recipe, seed, root, walk, firsts)
            if back is None:
                break
            attempts, chosen = back
            ranks = [0] * len(attempts)
            start_dirs = [ex[k].path.name for ex, k in firsts[: len(attempts)]]
            outcomes[0] = _first_outcome(firsts, chosen)
            if walk is not None and len(firsts) > 1:
                every = [a for ex, _ in firsts for a in ex]
                went_on = sum(len(ex) for ex, _ in firsts[:chosen]) + firsts[chosen][1]
                _write_attempts(recipe.stages[0], every, went_on, [None] * len(every))
        else:
            got_set = _attempt_set(recipe, i, seed, root, walk,
                                   functools.partial(_start_of, st, starts),
                                   functools.partial(_restart_line, st, starts))  # fmt: skip
            if got_set is None:
                break
            attempts, ranks, chosen = got_set
        carried = outcomes[-1].learned if outcomes else {}
        if i and st.restart_from != "first":
            chosen_start = _start_of(st, starts, chosen)[1]
            carried = chosen_start.learned if chosen_start is not None else {}
        if walk is not None and len(attempts) > 1:
            _write_attempts(st, attempts, chosen, ranks, start_dirs)
        outcomes.append(_merge_attempts(attempts, chosen))
        if st.polishes:
            if walk is not None:
                polish = _polish(recipe, seed, outcomes, root, walk)
            elif (outcomes[-1].path / POLISH).is_file():
                polish = read_json_object(outcomes[-1].path / POLISH)
            else:
                break
            base = outcomes[-1]
            outcomes[-1] = _polished(base, polish)
        if st.gate:
            if walk is not None:
                polished = None
                if st.polishes and st.gate_top > 1:
                    polished = _polish_candidates(base, polish, st.gate_top)
                gate = _gate(recipe, seed, outcomes, root, walk, carried, polished)
            elif (outcomes[-1].path / GATE).is_file():
                gate = read_json_object(outcomes[-1].path / GATE)
            else:
                break
            if st.polishes and "polish_choice" in gate:  # the gate kept another combination
                outcomes[-1] = _polished(base, {**polish, "chosen": gate["polish_choice"]})
            outcomes[-1] = _gated(outcomes[-1], gate, carried)
            if gate["passed"]:
                rest = len(recipe.stages) - i - 1
                if walk is not None and rest:
                    walk.say(f"stage {i + 1} ({st.name}): its pick passed the gate; the "
                             f"{rest} later stages are skipped")  # fmt: skip
                break
    return outcomes


def _starts(
    recipe: Recipe, i: int, outcomes: Sequence[StageOutcome]
) -> list[tuple[int, StageOutcome]]:
    """Where stage `i`'s attempts may start, each with its rank in the previous re-test.

    The previous stage's pick (rank 0), then, for a stage that restarts ``from "next"``,
    its other re-tested candidates that meet its restart tests (`Stage.meets`), in ranking
    order, each with the gains learned with it. Empty for the first stage.
    """
    if not outcomes:
        return []
    prev, prev_stage, st = outcomes[-1], recipe.stages[i - 1], recipe.stages[i]
    starts = [(0, prev)]
    sel = prev.path / SELECTION
    wanted = st.restart_from == "next" and st.max_restarts > 0  # else only the pick is used
    if wanted and prev_stage.select_top > 0 and sel.is_file():
        before = outcomes[-2].learned if len(outcomes) > 1 else {}
        for rank, entry in enumerate(read_json_object(sel)["ranking"]):
            c = replace(_as_candidate(prev, entry, before), gate=None, polish=None)
            if c.pick != prev.pick and prev_stage.meets(c):
                starts.append((rank, c))
    return starts


def _start_of(
    st: Stage, starts: Sequence[tuple[int, StageOutcome]], attempt: int
) -> tuple[int, StageOutcome | None]:
    """Attempt `attempt`'s start and its rank in the previous stage's re-test (0: the pick).

    ``restart_from="next"`` takes the candidates in turn and the pick once they run out;
    "same", the pick every time. (0, None) for the first stage: a random population.
    """
    if not starts:
        return 0, None
    if st.restart_from == "next" and 0 < attempt < len(starts):
        return starts[attempt]
    return starts[0]


def _start_line(st: Stage, starts: Sequence[tuple[int, StageOutcome]], attempt: int) -> str:
    rank, start = _start_of(st, starts, attempt)
    if start is None:
        return "a fresh random population"
    if rank == 0:
        return "the same pick"
    return f"the previous stage's candidate {rank + 1} (re-test {_retest_line(start)})"


def _restart_line(st: Stage, starts: Sequence[tuple[int, StageOutcome]], attempt: int) -> str:
    """The refusal line's restart words after attempt `attempt` of a stage after the first."""
    return (
        f"{attempt + 1}/{st.max_restarts} from {_start_line(st, starts, attempt + 1)} with a "
        "fresh seed"
    )


def stage_outcomes(
    root: str | os.PathLike[str],
) -> tuple[Recipe, int, list[StageOutcome]]:
    """The recipe in `root`, its seed and the outcome of each finished stage, in order.

    Read-only: the same outcomes `run_recipe` goes on from (each stage's accepted attempt,
    every attempt's cost), up to the first stage that has not finished.

    Raises:
        MartaInputError: `root` is not a recipe directory.
    """
    root = Path(root)
    if not is_recipe_dir(root):
        raise MartaInputError(f"{root} is not a recipe directory (no {RECIPE})")
    doc = read_json_object(root / RECIPE)
    recipe = Recipe.from_dict(doc["recipe"])
    seed = check_seed("seed", doc.get("seed"))
    outcomes = _stages(recipe, seed, root, None)
    return recipe, seed, outcomes


def _train_stage(
    recipe: Recipe,
    i: int,
    st: Stage,
    attempt: int,
    seed: int,
    pick: list[float] | None,
    path: Path,
    walk: _Walk,
    learned: Mapping[str, float] | None = None,
    rank: int = 0,
) -> None:
    """Train (or resume) one attempt of a stage, then re-test its fittest genomes.

    `rank`: the start's rank in the previous stage's re-test (0: its pick).
    """
    from marta.api import _run_training
    from marta.runs import Run

    execution, say = walk.execution, walk.say

    again = f", restart {attempt}" if attempt else ""
    say(f"stage {i + 1}/{len(recipe.stages)}: {st.name}{again} ({st.description})")
    scan = None
    if st.scan and pick is not None:
        # Deterministic, so a scan lost to a crash before it was written is walked again.
        if (path / SCAN).is_file():
            scan = read_json_object(path / SCAN)
        else:
            scan = _scan(st, i, attempt, seed, pick, learned, execution, say)
        learned = {**(learned or {}), **scan["chosen"]}
        say(f"stage {i + 1} ({st.name}): starting from {scan['chosen']}")
    cfg = stage_config(st, stage_seed(seed, i, 0, attempt), pick, learned)
    if (path / CONFIG).is_file():
        run = Run.open(path)
        if run.config.result_hash() != cfg.result_hash():
            run.close()
            raise MartaInputError(f"{path} was not made by this recipe stage; not resuming")
    else:
        path.parent.mkdir(parents=True, exist_ok=True)
        start = (
            start_record(recipe, seed) | {"seed": cfg.seed}
            if pick is None
            else {"kind": "previous stage's pick", "stage": recipe.stages[i - 1].name}
            | ({"kind": "previous stage's candidate", "rank": rank + 1} if rank else {})
            | ({"scan": scan["chosen"]} if scan is not None else {})
        )
        extra = {
            "recipe": {"name": recipe.name, "seed": seed, "stage": st.name, "attempt": attempt},
            "start": start,
        }
        run = Run.create(path, cfg, execution={**execution.record(), **extra})
    if scan is not None and not (path / SCAN).is_file():
        atomic_write_json(path / SCAN, scan)
    try:
        if not run.done:
            _run_training(run, execution, walk.progress, say)
        else:
            run._status("complete", len(run.history) - 1)
    finally:
        run.close()
    if st.select_top > 0:
        sel = _selection(st, i, attempt, seed, path, cfg, execution, say)
        atomic_write_json(path / SELECTION, sel)


def _retest_line(o: StageOutcome) -> str:
    rt = o.retest
    if rt is None:
        return "none"
    return f"{rt['trials_up']}/{rt['trials']} up, dx {rt['mean_dx_m']:.2f} m"


def _write_attempts(
    st: Stage,
    attempts: list[StageOutcome],
    chosen: int,
    ranks: Sequence[int | None],
    start_dirs: Sequence[str] | None = None,
) -> None:
    """Write ``attempts.json`` in the stage's first directory.

    Each attempt's verdict, its start (``start_rank``: 1 for the previous stage's pick, K
    for its re-test's K-th candidate; absent for a first stage; ``start_dir``: the first
    stage's attempt it started from, for a stage that restarts ``from "first"``) and which
    went on: the report cannot ask `Stage.accepts`.
    """
    dirs = list(start_dirs) if start_dirs is not None else [None] * len(attempts)
    atomic_write_json(
        attempts[0].path / ATTEMPTS,
        {
            "format": ATTEMPTS_FORMAT,
            "attempts": [
                {"dir": a.path.name, "accepted": st.accepts(a), "retest": a.retest}
                | ({"start_rank": r + 1} if r is not None else {})
                | ({"start_dir": d} if d is not None else {})
                for a, r, d in zip(attempts, ranks, dirs, strict=True)
            ],
            "chosen": chosen,
        },
    )


def _merge_attempts(attempts: list[StageOutcome], chosen: int | None = None) -> StageOutcome:
    """One outcome for a stage: the chosen attempt's pick (the last by default).

    Its cost is every attempt's.
    """
    last = attempts[-1 if chosen is None else chosen]
    return replace(
        last,
        evaluations=sum(a.evaluations for a in attempts),
        wall_seconds=sum(a.wall_seconds for a in attempts),
        attempts=len(attempts),
    )


def run_recipe(
    root: str | os.PathLike[str],
    recipe: Recipe | None = None,
    seed: int | None = None,
    *,
    execution: Any,
    force: bool = False,
    progress: bool = True,
    say: Say,
    report: bool = True,
) -> RecipeResult:
    """Run (or, with `recipe` None, resume) a recipe in `root`.

    Args:
        root: The recipe directory.
        recipe: The recipe to start; None to resume the one in ``root/recipe.json``.
        seed: The recipe's seed (new runs only).
        execution: `marta.api.Execution` (backend, workers, Ray address).
        force: Replace an existing recipe directory.
        progress: Progress bars on stderr.
        say: Where the one-line announcements go.
        report: Write ``report.html`` and each stage's page at the end (about 3 s of
            replay and plotting per stage; `marta report DIR` writes them later).

    Raises:
        MartaInputError: a bad recipe, seed or directory, or a directory held by another
            process.
    """
    from marta.robustness import DEFAULT_SEED as BAR_SEED
    from marta.runs import RunLock, claim_directory

    t0 = time.perf_counter()
    root = Path(root)
    if recipe is None:
        if not is_recipe_dir(root):
            raise MartaInputError(f"{root} is not a recipe directory (no {RECIPE})")
        doc = read_json_object(root / RECIPE)
        if doc.get("format") != RECIPE_FORMAT:
            raise MartaInputError(f"{root / RECIPE} is not a {RECIPE_FORMAT} file")
        recipe = Recipe.from_dict(doc["recipe"])
        seed = check_seed("seed", doc.get("seed"))
        lock = RunLock(root)
    else:
        seed = check_seed("seed", seed)
        if recipe.bar and seed == BAR_SEED:
            raise MartaInputError(f"seed = {seed} is the bar's held-out seed; choose another")
        from marta.control.tfs import LOWER, UPPER

        centre = [float(v) for v in (LOWER + UPPER) / 2.0]  # a stand-in pick, in bounds
        for i, st in enumerate(recipe.stages):  # every stage resolves before anything runs
            stage_config(st, stage_seed(seed, i), None if i == 0 else centre).make_optimizer()
        gt = recipe.gate_trials
        if any(st.gate for st in recipe.stages) and (
            isinstance(gt, bool) or not isinstance(gt, int) or not 1 <= gt <= 1000
        ):
            raise MartaInputError(f"recipe {recipe.name}: gate_trials = {gt!r}; allowed: 1-1000")
        for i, st in enumerate(recipe.stages):
            if st.restart_from == "first" and (
                i != 1 or recipe.stages[0].gate or recipe.stages[0].polishes
            ):
                # Its restarts re-run the first stage's training only.
                raise MartaInputError(
                    f"recipe {recipe.name}, stage {st.name}: restart_from = 'first' is allowed "
                    "for the second stage only, after a first stage without gate or polish"
                )
            top, most = st.gate_top, max(1, st.select_top)
            if isinstance(top, bool) or not isinstance(top, int) or not 1 <= top <= most:
                raise MartaInputError(
                    f"recipe {recipe.name}, stage {st.name}: gate_top = {top!r}; allowed: "
                    f"1-{most} (its select_top)"
                )
        lock = claim_directory(root, force, check_replaceable_recipe, "marta recipe")
        atomic_write_json(root / RECIPE, recipe_doc(recipe, seed, root))
    bar_doc: dict[str, Any] | None = None
    current = 0

    def running(i: int) -> None:
        nonlocal current
        current = i
        _write_status(root, "running", i)

    try:
        outcomes = _stages(recipe, seed, root, _Walk(execution, progress, say, running))
        chosen = chosen_stage(outcomes)
        best = pick_gait(recipe, seed, outcomes, root, chosen)
        atomic_write_json(root / BEST, best)
        current = len(recipe.stages)
        if recipe.bar:
            from marta.gait import gait_from_dict
            from marta.robustness import check_bar

            bar_file = root / BAR_DIR / "bar.json"
            if bar_file.is_file():
                bar_doc = read_json_object(bar_file)
            else:
                _write_status(root, "running", current)
                say(f"the bar: {recipe.bar_trials} held-out trials per item (seed {BAR_SEED})")
                res = check_bar(
                    gait_from_dict(best, str(root / BEST)),
                    out_dir=root / BAR_DIR,
                    trials=recipe.bar_trials,
                    seed=BAR_SEED,
                    workers=execution.workers,
                    progress=progress,
                )
                bar_doc = res.to_dict()
                say(res.summary())
        if report:
            from marta.reporting.recipe import write_recipe_report

            say(f"writing {root / 'report.html'} (`marta report {root}` adds the videos)")
            write_recipe_report(root, video=False, quiet=True)
    except KeyboardInterrupt:
        _write_status(root, "interrupted", current)
        lock.release()
        raise
    except BaseException:
        _write_status(root, "failed", current)
        lock.release()
        raise
    _write_status(root, "complete", current)
    lock.release()
    return RecipeResult(
        root, recipe, seed, outcomes, best, bar_doc, time.perf_counter() - t0, chosen
    )


# ------------------------------------------------------------------ the API
def train_recipe(
    recipe: str | Recipe,
    out: str | os.PathLike[str],
    *,
    seed: int = 100,
    backend: str = "process",
    workers: int | None = None,
    ray_address: str | None = None,
    force: bool = False,
    progress: bool = True,
    say: Say | None = None,
    report: bool = True,
) -> RecipeResult:
    """Run a staged recipe from a random population into `out` (``marta train --recipe``).

    Args:
        recipe: A `RECIPES` name or a `Recipe`.
        out: The recipe directory (must not exist, or be empty, or be a recipe with `force`).
        seed: The recipe's seed; every stage's seed derives from it.
        backend: "serial", "process" or "ray" (does not change the result).
        workers: Workers (does not change the result).
        ray_address: An existing Ray cluster.
        force: Replace an existing recipe directory at `out`.
        progress: Show progress on stderr.
        say: Where the one-line announcements go (None: stderr).
        report: Write ``report.html`` at the end (`run_recipe`).

    Raises:
        MartaInputError: an unknown recipe, a bad seed or an unusable `out`.
    """
    from marta.api import Execution, _stderr

    execution = Execution(backend, workers, ray_address)
    rec = get_recipe(recipe) if isinstance(recipe, str) else recipe
    return run_recipe(out, rec, seed, execution=execution, force=force, progress=progress,
                      say=say or _stderr, report=report)  # fmt: skip


def resume_recipe(
    path: str | os.PathLike[str],
    *,
    backend: str = "process",
    workers: int | None = None,
    ray_address: str | None = None,
    progress: bool = True,
    say: Say | None = None,
    report: bool = True,
) -> RecipeResult:
    """Continue a recipe directory to exactly the result of an uninterrupted recipe.

    Args:
        path: The recipe directory.
        backend: "serial", "process" or "ray" (does not change the result).
        workers: Workers.
        ray_address: An existing Ray cluster.
        progress: Show progress on stderr.
        say: Where the one-line announcements go (None: stderr).
        report: Write ``report.html`` at the end (`run_recipe`).

    Raises:
        MartaInputError: not a recipe directory, held by another process, or a stage that
            this recipe did not make.
    """
    from marta.api import Execution, _stderr
    from marta.config import kernels_changed

    execution = Execution(backend, workers, ray_address)
    if is_recipe_dir(path) and (
        warn := kernels_changed(read_json_object(Path(path) / RECIPE).get("versions"))
    ):
        (say or _stderr)(warn)
    return run_recipe(path, execution=execution, progress=progress, say=say or _stderr,
                      report=report)  # fmt: skip
