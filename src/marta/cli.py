"""The ``marta`` command: parse the arguments, call the Python API (`marta.api`), print.

Every command prints a short human summary, or with ``--json`` one JSON object on stdout
(progress always goes to stderr). Exit codes: 0 ok; 2 bad input or a fixable environment
problem (one line ``error: ...`` on stderr, no traceback); 1 an internal failure; 130 when
interrupted (Ctrl-C or SIGTERM), with the command that resumes.
"""

from __future__ import annotations

import argparse
import errno
import json
import math
import os
import sys
from pathlib import Path
from typing import Any

from marta import __version__
from marta.errors import MartaInputError


class _Parser(argparse.ArgumentParser):
    """argparse that reports bad arguments as one-line `MartaInputError`s (exit 2)."""

    def error(self, message: str) -> None:  # type: ignore[override]  # noqa: D102
        raise MartaInputError(f"{self.prog}: {message}")


class _Help(argparse.ArgumentDefaultsHelpFormatter):
    """Help that shows every flag's default."""


def _out(args: argparse.Namespace, obj: Any, text: str | None = None) -> None:
    """Print `obj` as one JSON object (--json) or `text` (else a readable JSON)."""
    d = obj.to_dict() if hasattr(obj, "to_dict") else obj
    if getattr(args, "json", False):
        print(json.dumps(d))
    elif text is not None:
        print(text)
    else:
        print(json.dumps(d, indent=2))


def _number(kind: type, name: str, minimum: float = 0.0, maximum: float = math.inf) -> Any:
    def conv(s: str) -> Any:
        try:
            v = kind(s)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{name} must be a{'n integer' if kind is int else ' number'}, got {s!r}"
            ) from None
        if (isinstance(v, float) and not math.isfinite(v)) or not (minimum <= v <= maximum):
            raise argparse.ArgumentTypeError(f"{name} = {s} is outside [{minimum:g}, {maximum:g}]")
        return v

    return conv


def _seed(s: str) -> int:
    try:
        v = int(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"seed must be an integer, got {s!r}") from None
    if not 0 <= v < 2**63:
        raise argparse.ArgumentTypeError(f"seed = {s} is outside [0, 2**63)")
    return v


def _push(args: argparse.Namespace) -> Any:
    """The --push-* flags as an `api.Push` (None without --push-n); lone flags are errors."""
    from marta.api import Push

    if not args.push_n:
        given = [
            f for f, v in (("--push-at", args.push_at), ("--push-dir", args.push_dir),
                           ("--push-duration", args.push_duration)) if v is not None
        ]  # fmt: skip
        if given:
            raise MartaInputError(f"{', '.join(given)} without --push-n does nothing")
        return None
    return Push(
        args.push_n,
        args.push_dir or "+x",
        2.0 if args.push_at is None else args.push_at,
        args.push_duration or 0.1,
    )


# ------------------------------------------------------------------ commands
def cmd_info(args: argparse.Namespace) -> int:
    """Robot facts from the model itself."""
    from marta.api import info

    facts = info()
    text = (
        f"Marta: {facts['dof']} DOF, {facts['mass_kg']} kg, {facts['height_m']} m, feet "
        f"{facts['foot']['length_m']} x {facts['foot']['width_m']} m, "
        f"{len(facts['sensors']['imu'])} IMUs, {facts['sensors']['foot_force']['left']} pads "
        f"per foot; physics {facts['sim_dt_s'] * 1000:g} ms, control "
        f"{facts['ctrl_dt_s'] * 1000:g} ms (--json for every joint)"
    )
    _out(args, facts, text)
    return 0


def cmd_stand(args: argparse.Namespace) -> int:
    """Stand at home (optionally pushed) and report the trunk's tilt."""
    from marta.api import stand

    r = stand(
        seconds=args.seconds, waist=args.waist, seed=args.seed, gains=args.gains, push=_push(args)
    )
    _out(args, r, r.summary())
    return 0


def cmd_trajectory(args: argparse.Namespace) -> int:
    """The open-loop TFS outputs as the thesis writes them."""
    from marta.control.tfs import trajectory_table, write_trajectory_csv

    gait = _gait(args.genome)
    if args.json:
        columns, table = trajectory_table(gait.genome, args.seconds, ctrl_dt=args.ctrl_dt)
        _out(args, {"columns": list(columns), "rows": table.tolist()})
    else:
        write_trajectory_csv(gait.genome, args.seconds, sys.stdout, ctrl_dt=args.ctrl_dt)
    return 0


def _gait(path: str | None) -> Any:
    from marta.gait import load_gait

    return load_gait(path)


def cmd_walk(args: argparse.Namespace) -> int:
    """Run a gait for seeded, perturbed trials."""
    from marta.api import walk

    if args.replay and (args.trials is not None or args.seconds is not None):
        raise MartaInputError("--replay takes the trials and their length from the run")
    gait = _gait(args.genome)
    res = walk(
        gait,
        trials=args.trials or 3,
        seconds=args.seconds,
        seed=args.seed,
        experiment=args.experiment,
        gains=args.gains,
        push=_push(args),
        scene=args.scene,
        latency_ms=args.latency_ms,
        replay=args.replay,
        video=args.video,
        say=None if args.quiet else _say,
    )
    for note in res.overrides:
        _say(f"override: {note}")
    text = res.summary() + (f"\nvideo: {res.video} (log: {Path(res.video).with_suffix('.npz')})"
                            if res.video else "")  # fmt: skip
    _out(args, res, text)
    return 0


def _say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def cmd_scene(args: argparse.Namespace) -> int:
    """Write a scene file for `walk --scene`."""
    from marta import scenes

    _check_writable_file(args.out, "--out")
    if args.kind == "slope":
        text = scenes.slope(args.deg, args.dir)
    elif args.kind == "bumps":
        text = scenes.bumps(args.height_mm, args.seed, args.coverage)
    elif args.kind == "contact":
        text = scenes.contact(args.cone, args.impratio, args.solref_scale)
    else:
        text = scenes.flat()
    path = scenes.write_scene(text, args.out)
    title = text.split("<!--", 1)[1].split("(written", 1)[0].strip()
    _out(args, {"scene": str(path), "title": title}, f"{title} -> {path}")
    return 0


def cmd_robustness(args: argparse.Namespace) -> int:
    """Walk a gait through the standard robustness suite (survival against magnitude)."""
    from marta.robustness import DEFAULT_SECONDS, DEFAULT_TRIALS, check_bar, run_suite

    if args.bar:
        if args.quick or args.factors is not None:
            raise MartaInputError("--bar runs the acceptance bar only: drop --quick/--factors")
        bar = check_bar(
            _gait(args.gait),
            out_dir=args.out,
            trials=DEFAULT_TRIALS if args.trials is None else args.trials,
            seconds=DEFAULT_SECONDS if args.seconds is None else args.seconds,
            seed=args.seed,
            workers=args.workers,
            progress=not args.json,
        )
        _out(args, bar, bar.summary() + f"\n{bar.wall_s:.0f} s -> {bar.out_dir / 'bar.json'}")
        return 0 if bar.passed else 1
    res = run_suite(
        _gait(args.gait),
        out_dir=args.out,
        trials=args.trials,
        seconds=args.seconds,
        seed=args.seed,
        quick=args.quick,
        factors=args.factors,
        workers=args.workers,
        progress=not args.json,
    )
    text = (
        res.summary() + f"\n{res.wall_s:.0f} s -> {res.files['html']} (data: {res.files['json']})"
    )
    _out(args, res, text)
    return 0


def cmd_experiments(args: argparse.Namespace) -> int:
    """List the registry."""
    from marta.api import experiments

    rows = {
        n: {
            "description": e.description,
            "fitness": e.fitness,
            "ankle": e.controller.ankle.strategy,
            "waist": dict(e.controller.waist.modes),
            "seconds": e.seconds,
            "trials": e.trials,
            "thesis": e.thesis,
            "perturbation": e.perturbation.to_dict(),
        }
        for n, e in experiments().items()
    }
    text = "\n".join(
        f"{n:8s} {r['fitness']}  {r['ankle']}  {r['description']}" for n, r in rows.items()
    )
    _out(args, {"experiments": rows}, text)
    return 0


def cmd_train(args: argparse.Namespace) -> int:
    """Learn a gait with the GA or CMA-ES into a run directory."""
    from marta.api import train
    from marta.recipes import train_recipe

    if args.recipe is not None:
        given = [
            flag
            for flag, value in (
                ("--experiment", args.experiment),
                ("--optimizer", args.optimizer),
                ("--fitness", args.fitness),
                ("--preset", args.preset),
                ("--population", args.population),
                ("--generations", args.generations),
                ("--trials", args.trials),
                ("--seconds", args.seconds),
                ("--gains", args.gains),
                ("--init-genome", args.init_genome),
                ("--sigma0", args.sigma0),
                ("--crossover", args.crossover),
                ("--mutation", args.mutation),
                ("--p-mutation", args.p_mutation),
                ("--eta-c", args.eta_c),
                ("--eta-m", args.eta_m),
                ("--dedupe", True if args.dedupe else None),
                ("--learn", args.learn),
            )
            if value is not None
        ]
        if given:
            raise MartaInputError(
                f"--recipe sets every stage's training; drop {', '.join(given)} "
                "(marta train --recipe NAME --seed S --out DIR)"
            )
        rec = train_recipe(
            args.recipe,
            args.out,
            seed=args.seed,
            backend=args.backend,
            workers=args.workers,
            ray_address=args.ray_address,
            force=args.force,
            progress=not args.quiet,
        )
        _out(args, rec, rec.summary())
        return 0
    if args.experiment is None:
        raise MartaInputError("train: give --experiment NAME (or --recipe NAME)")
    # Only the flags given become options: a default written out would change the run's hash.
    options = {
        key: value
        for key, value in (
            ("crossover", args.crossover),
            ("mutation", args.mutation),
            ("p_mutation", args.p_mutation),
            ("eta_c", args.eta_c),
            ("eta_m", args.eta_m),
            ("dedupe", True if args.dedupe else None),
        )
        if value is not None
    }
    if options and (args.optimizer or "ga") != "ga":
        raise MartaInputError(
            f"--{next(iter(options)).replace('_', '-')} applies to --optimizer ga only"
        )
    res = train(
        args.experiment,
        args.out,
        preset=args.preset,
        optimizer=args.optimizer or "ga",
        fitness=args.fitness,
        population=args.population,
        generations=args.generations,
        trials=args.trials,
        seconds=args.seconds,
        seed=args.seed,
        gains=args.gains,
        init_genome=args.init_genome,
        sigma0=args.sigma0,
        options=options,
        learn=args.learn,
        backend=args.backend,
        workers=args.workers,
        ray_address=args.ray_address,
        force=args.force,
        progress=not args.quiet,
    )
    _out(args, res, res.summary())
    return 0


def cmd_resume(args: argparse.Namespace) -> int:
    """Continue a run to exactly the result of an uninterrupted one."""
    from marta.api import resume
    from marta.recipes import is_recipe_dir, resume_recipe

    if is_recipe_dir(args.dir):
        if args.generations is not None:
            raise MartaInputError(f"{args.dir} is a recipe: its stages fix their generations")
        rec = resume_recipe(
            args.dir,
            backend=args.backend,
            workers=args.workers,
            ray_address=args.ray_address,
            progress=not args.quiet,
        )
        _out(args, rec, rec.summary())
        return 0
    res = resume(
        args.dir,
        generations=args.generations,
        backend=args.backend,
        workers=args.workers,
        ray_address=args.ray_address,
        progress=not args.quiet,
    )
    _out(args, res, res.summary())
    return 0


def cmd_tune(args: argparse.Namespace) -> int:
    """Tune a waist PID (Ziegler–Nichols or Q-learning) on the standing robot."""
    from marta.tuning.robot import tune

    if args.episodes is not None and args.method != "qlearning":
        raise MartaInputError("--episodes applies to --method qlearning only")
    if args.out:
        _check_writable_file(args.out, "--out")
    result = tune(
        args.method,
        args.joint,
        episodes=args.episodes or 20,
        seed=args.seed,
        out=args.out,
        progress=not args.json,
    )
    d = result.to_dict()
    text = None
    if {"kp", "ki", "kd"} <= set(d):
        text = (
            f"{args.method} on {args.joint}: kp {d['kp']:.4g}, ki {d['ki']:.4g} 1/s, "
            f"kd {d['kd']:.4g} s" + (f" -> {args.out}" if args.out else "")
        )
    _out(args, d, text)
    return 0


def _check_writable_file(path: str, flag: str) -> None:
    """A file we are about to write: its folder must exist and be writable, it not a dir."""
    p = Path(path)
    if p.is_dir():
        raise MartaInputError(f"{flag} {p} is a directory; give a file name")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise MartaInputError(f"{flag} {p}: folder {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise MartaInputError(f"{flag} {p}: folder {parent} is not writable")


def cmd_report(args: argparse.Namespace) -> int:
    """Write DIR/report.html with its figures and the best individual's video."""
    from marta.api import report

    if not Path(args.dir).is_dir():
        raise MartaInputError(f"{args.dir} is not a run directory")
    path = report(args.dir, video=not args.no_video, seconds=args.seconds)
    _out(args, {"report": str(path)}, f"report: {path}")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    """Compare several run directories (markdown table + compare.md/json/png)."""
    from marta.api import compare

    out = Path(args.out)
    if not out.is_dir() or not os.access(out, os.W_OK | os.X_OK):
        raise MartaInputError(f"--out {out} is not a writable directory")
    md, rows, files = compare(args.dirs, out)
    if args.json:
        _out(args, {"runs": rows, "files": {k: str(v) for k, v in files.items()}})
    else:
        print(md)
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    """Throughput: raw physics, closed loop, and evaluator scaling."""
    from marta.bench import run_bench

    res = run_bench(quick=args.quick, max_workers=args.workers, backends=args.backends)
    _out(args, res.to_dict(), res.summary())
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    """Replay a gait in the interactive MuJoCo viewer with the controller running live."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise MartaInputError(
            "marta view needs a display (DISPLAY is not set); "
            "use `marta walk --video out.mp4` on a headless machine"
        )
    from marta.api import _override
    from marta.viewer import view

    gait = _gait(args.genome)
    exp, _ = _override(gait, args.experiment, args.gains)
    view(exp, gait.genome, seconds=args.seconds or exp.seconds, seed=args.seed)
    return 0


# ------------------------------------------------------------------ parser
def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand (choices come from the registries)."""
    from marta import robot
    from marta.config import DEFAULT_SEED, OPTIMIZERS, PRESETS
    from marta.evaluation.base import BACKENDS
    from marta.experiments import EXPERIMENTS
    from marta.fitness import FITNESS

    p = _Parser(
        prog="marta",
        description="Decoupled TFS + waist-PID walking for the Marta humanoid in MuJoCo.",
        formatter_class=_Help,
    )
    p.add_argument("--version", action="version", version=f"marta {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def cmd(name: str, help: str) -> argparse.ArgumentParser:
        return sub.add_parser(name, help=help, description=help, formatter_class=_Help)

    def json_flag(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("--json", action="store_true", help="print one JSON object on stdout")

    def push_flags(sp: argparse.ArgumentParser) -> None:
        sp.add_argument(
            "--push-n",
            type=_number(float, "--push-n", 0.0, 500.0),
            default=None,
            help="push the chest with this force [N]",
        )
        sp.add_argument(
            "--push-dir",
            choices=("+x", "-x", "+y", "-y", "x", "y"),
            default=None,
            help="push direction (+x forward, +y to the robot's left; default +x)",
        )
        sp.add_argument(
            "--push-at",
            type=_number(float, "--push-at", 0.0, 3600.0),
            default=None,
            help="push start [s] (default 2)",
        )
        sp.add_argument("--push-duration", type=_number(float, "--push-duration", 0.01, 10.0),
                        default=None, help="push duration [s] (default 0.1)")  # fmt: skip

    seconds = _number(float, "--seconds", 0.01, 3600)

    s = cmd("info", "robot facts read from the model")
    json_flag(s)
    s.set_defaults(fn=cmd_info)

    s = cmd("stand", "stand at home, optionally pushed on the chest")
    s.add_argument("--seconds", type=seconds, default=10.0, help="trial length [s]")
    s.add_argument("--waist", choices=("fixed", "pid"), default="fixed",
                   help="rigid trunk (EXP-01) or the waist PID (EXP-05)")  # fmt: skip
    s.add_argument("--seed", type=_seed, default=0, help="trial seed")
    s.add_argument("--gains", help="waist gains JSON (marta tune output); --waist pid only")
    push_flags(s)
    json_flag(s)
    s.set_defaults(fn=cmd_stand)

    s = cmd("trajectory", "the open-loop TFS outputs (thesis eq. 96-109), CSV on stdout")
    s.add_argument("--genome", required=True, help="genome or gait JSON")
    s.add_argument("--seconds", type=seconds, default=6.0, help="length [s]")
    s.add_argument("--ctrl-dt", type=_number(float, "--ctrl-dt", 1e-4, 1.0), default=0.01,
                   help="sample period [s]")  # fmt: skip
    s.add_argument("--csv", action="store_true", help="CSV on stdout (the default)")
    json_flag(s)
    s.set_defaults(fn=cmd_trajectory)

    def gait_args(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("--genome", help="gait file, run directory or genome JSON "
                        "(default: the shipped gait)")  # fmt: skip
        sp.add_argument(
            "--experiment",
            choices=tuple(EXPERIMENTS),
            default=None,
            help="replace the gait file's experiment (reported as an override)",
        )
        sp.add_argument("--gains", help="replace waist gains (JSON; reported as an override)")
        sp.add_argument(
            "--seconds",
            type=seconds,
            default=None,
            help="trial length [s] (default: the experiment's, 35)",
        )
        sp.add_argument("--seed", type=_seed, default=0, help="seed of the trials")  # fmt: skip

    s = cmd("walk", "run a gait for seeded, perturbed trials")
    gait_args(s)
    s.add_argument(
        "--trials",
        type=_number(int, "--trials", 1, 1000),
        default=None,
        help="number of trials (default 3)",
    )
    s.add_argument(
        "--replay",
        action="store_true",
        help="re-run the trials a run's best.json was scored on (its seeds)",
    )
    s.add_argument("--scene", help="an MJCF scene including the robot (see marta scene)")
    s.add_argument(
        "--latency-ms",
        type=_number(float, "--latency-ms", 0.0, 500.0),
        default=0.0,
        help="actuator latency [ms], a multiple of the 2 ms physics step",
    )
    s.add_argument("--video", help="write an MP4 of the first trial (and its log as .npz)")
    s.add_argument("--quiet", action="store_true", help="no per-trial lines on stderr")
    push_flags(s)
    json_flag(s)  # fmt: skip
    s.set_defaults(fn=cmd_walk)

    s = cmd("scene", "write a scene file: a slope, random bumps or another contact model")
    s.add_argument("kind", choices=("flat", "slope", "bumps", "contact"), help="what to write")
    s.add_argument(
        "--deg",
        type=_number(float, "--deg", 0.0, 30.0),
        default=3.0,
        help="slope inclination [deg]",
    )
    s.add_argument(
        "--dir",
        choices=("up", "down", "left", "right"),
        default="up",
        help="where the slope rises, seen by the robot walking along +x",
    )
    s.add_argument(
        "--height-mm",
        type=_number(float, "--height-mm", 0.1, 50.0),
        default=5.0,
        help="bump height [mm]",
    )
    s.add_argument(
        "--coverage",
        type=_number(float, "--coverage", 0.01, 0.8),
        default=0.2,
        help="fraction of the path the bumps cover",
    )
    s.add_argument("--seed", type=_seed, default=0, help="seed of the bump layout")
    s.add_argument(
        "--cone",
        choices=("pyramidal", "elliptic"),
        default="elliptic",
        help="friction cone (contact)",
    )
    s.add_argument(
        "--impratio",
        type=_number(float, "--impratio", 1.0, 100.0),
        default=10.0,
        help="frictional/normal impedance ratio (contact)",
    )
    s.add_argument(
        "--solref-scale",
        type=_number(float, "--solref-scale", 0.25, 10.0),
        default=1.0,
        help="contact time constant x this (contact; 2 = softer)",
    )
    s.add_argument("--out", required=True, help="the scene file to write (.xml)")
    json_flag(s)  # fmt: skip
    s.set_defaults(fn=cmd_scene)

    from marta import robustness

    s = cmd("robustness", "the robustness suite: survival against magnitude, per factor")
    s.add_argument("gait", nargs="?", default=None,
                   help="gait file or run directory (default: the shipped gait)")  # fmt: skip
    s.add_argument("--out", default="robustness", help="output folder (JSON, PNGs, HTML, scenes)")
    s.add_argument(
        "--trials",
        type=_number(int, "--trials", 1, 1000),
        default=None,
        help=f"trials per cell (default {robustness.DEFAULT_TRIALS}; "
        f"--quick: {robustness.QUICK_TRIALS})",
    )
    s.add_argument(
        "--seconds",
        type=seconds,
        default=None,
        help=f"trial length [s] (default {robustness.DEFAULT_SECONDS:g}; "
        f"--quick: {robustness.QUICK_SECONDS:g})",
    )
    s.add_argument("--seed", type=_seed, default=robustness.DEFAULT_SEED,
                   help="seed of every cell's trials")  # fmt: skip
    s.add_argument("--quick", action="store_true", help="a tiny subset (what CI runs)")
    s.add_argument(
        "--factors",
        default=None,
        help=f"comma-separated factors to run (default: {','.join(robustness.FACTORS)})",
    )
    s.add_argument("--bar", action="store_true",
                   help="only the acceptance bar (its cells and the 35 s flat floor); "
                   "exit 1 when the gait misses it")  # fmt: skip
    s.add_argument(
        "--workers",
        type=_number(int, "--workers", 1, 4096),
        default=None,
        help="worker processes (default: one per CPU; never changes the result)",
    )
    json_flag(s)
    s.set_defaults(fn=cmd_robustness)

    s = cmd("experiments", "list the experiment registry")
    json_flag(s)
    s.set_defaults(fn=cmd_experiments)

    def exec_args(sp: argparse.ArgumentParser) -> None:
        sp.add_argument(
            "--workers",
            type=_number(int, "--workers", 1, 4096),
            default=None,
            help="worker processes or Ray actors (default: one per CPU)",
        )
        sp.add_argument(
            "--backend",
            choices=tuple(BACKENDS),
            default="process",
            help="where genomes are evaluated (never changes the result)",
        )
        sp.add_argument(
            "--ray-address",
            default=None,
            help="an existing Ray cluster (host:port); --backend ray only",
        )
        sp.add_argument("--quiet", action="store_true", help="no progress on stderr")
        json_flag(sp)  # fmt: skip

    from marta.recipes import RECIPES

    s = cmd("train", "learn a gait (GA, CMA-ES, MAP-Elites, or a staged recipe) into a directory")
    s.add_argument(
        "--experiment",
        default=None,
        choices=tuple(EXPERIMENTS),
        help="the arm (see marta experiments); required unless --recipe",
    )
    s.add_argument(
        "--recipe",
        default=None,
        choices=tuple(RECIPES),
        help="staged training from a random population: "
        + "; ".join(f"{k}: {v.description}" for k, v in RECIPES.items()),
    )
    s.add_argument("--optimizer", choices=OPTIMIZERS, default=None,
                   help="search method (default ga)")  # fmt: skip
    s.add_argument(
        "--fitness",
        choices=tuple(FITNESS),
        type=str.upper,
        default=None,
        help="fitness function (default: the experiment's)",
    )
    s.add_argument(
        "--preset",
        choices=tuple(PRESETS),
        default=None,
        help="; ".join(f"{k}: {v.description}" for k, v in PRESETS.items()),
    )
    s.add_argument(
        "--population",
        type=_number(int, "--population", 2, 100000),
        help="population size (GA: the preset's, else 100; CMA-ES: pycma's 4 + 3 ln 9 = 10)",
    )
    s.add_argument(
        "--generations",
        type=_number(int, "--generations", 1, 100000),
        help="generations (default: the preset's, else 80)",
    )
    s.add_argument(
        "--trials",
        type=_number(int, "--trials", 1, 100),
        help="trials per genome (default: the preset's, else the experiment's)",
    )
    s.add_argument(
        "--seconds",
        type=_number(float, "--seconds", 0.1, 3600),
        help="trial length [s] (default: the preset's, else the experiment's)",
    )
    s.add_argument("--seed", type=_seed, default=DEFAULT_SEED, help="run seed")
    s.add_argument("--gains", help="waist gains JSON, recorded in the run's experiment")
    s.add_argument(
        "--init-genome",
        help="start from this genome (CMA-ES: mean; GA: a member); a gait file also "
        "starts the --learn gains it learned",
    )
    s.add_argument(
        "--sigma0",
        type=_number(float, "--sigma0", 1e-4, 1.0),
        default=None,
        help="CMA-ES initial step, bound-normalised (default 0.3; 0.05 with --init-genome)",
    )
    from marta.optim.ga import CROSSOVERS, MUTATIONS

    s.add_argument(
        "--crossover",
        choices=CROSSOVERS,
        default=None,
        help="GA crossover (default one_point, the thesis's; sbx: Deb's SBX)",
    )
    s.add_argument(
        "--mutation",
        choices=MUTATIONS,
        default=None,
        help="GA mutation (default per_gene; polynomial: Deb's)",
    )
    s.add_argument(
        "--p-mutation",
        type=_number(float, "--p-mutation", 0.0, 1.0),
        default=None,
        help="GA mutation probability per gene (default 0.3, the thesis's)",
    )
    s.add_argument(
        "--eta-c",
        type=_number(float, "--eta-c", 0.0, 1000.0),
        default=None,
        help="SBX distribution index (default 15)",
    )
    s.add_argument(
        "--eta-m",
        type=_number(float, "--eta-m", 0.0, 1000.0),
        default=None,
        help="polynomial mutation distribution index (default 20)",
    )
    s.add_argument(
        "--dedupe", action="store_true", help="GA: re-mutate children that copy a population member"
    )
    s.add_argument(
        "--learn",
        default=None,
        help="gains learned beside the genome, comma-separated: balance (the 8 walking-"
        "balance feedback gains), floor (floor_pitch, floor_roll: the floor feed-forward), "
        "swing (swing_lift, swing_toe: the swing foot's clearance), terrain "
        "(terrain_pitch, terrain_roll: the terrain adaptation), heading (heading_yaw: the "
        "heading hold), all (balance and "
        "waist_pitch_kp), or names; they start from the experiment's values and end in "
        "best.json's experiment",
    )
    s.add_argument("--out", required=True, help="the run (or recipe) directory")
    s.add_argument(
        "--force",
        action="store_true",
        help="replace --out if it is a marta run (never any other directory)",
    )  # fmt: skip
    exec_args(s)  # fmt: skip
    s.set_defaults(fn=cmd_train)

    s = cmd("resume", "continue a run (equals an uninterrupted run)")
    s.add_argument("dir", help="the run directory")
    s.add_argument("--generations", type=_number(int, "--generations", 1, 100000),
                   help="extend the budget to this many generations")  # fmt: skip
    exec_args(s)
    s.set_defaults(fn=cmd_resume)

    from marta.tuning.robot import METHODS

    s = cmd("tune", "tune a waist PID on the standing robot")
    s.add_argument("--method", choices=METHODS, required=True, help="tuning method")
    s.add_argument("--joint", choices=robot.WAIST_JOINTS, default="waist_pitch",
                   help="the waist DOF")  # fmt: skip
    s.add_argument(
        "--episodes",
        type=_number(int, "--episodes", 1, 100000),
        default=None,
        help="Q-learning episodes (default 20)",
    )
    s.add_argument("--seed", type=_seed, default=0, help="seed")
    s.add_argument("--out", help="write the gains JSON here")
    json_flag(s)  # fmt: skip
    s.set_defaults(fn=cmd_tune)

    s = cmd("report", "HTML report of a run directory")
    s.add_argument("dir", help="the run directory")
    s.add_argument("--no-video", action="store_true", help="skip the MP4")
    s.add_argument(
        "--seconds",
        type=_number(float, "--seconds", 0.1, 3600),
        default=None,
        help="replay length [s] (default: the run's trial length)",
    )
    json_flag(s)  # fmt: skip
    s.set_defaults(fn=cmd_report)

    s = cmd("compare", "compare run directories")
    s.add_argument("dirs", nargs="+", help="run directories")
    s.add_argument("--out", default=".", help="where compare.md/json/png go")
    json_flag(s)
    s.set_defaults(fn=cmd_compare)

    s = cmd("bench", "throughput benchmarks")
    s.add_argument("--quick", action="store_true", help="a short run (well under a minute)")
    s.add_argument(
        "--workers",
        type=_number(int, "--workers", 1, 4096),
        default=None,
        help="largest worker count of the scaling test (default: CPUs)",
    )
    s.add_argument("--backends", default="process,ray", help="comma-separated backends")
    json_flag(s)  # fmt: skip
    s.set_defaults(fn=cmd_bench)

    s = cmd("view", "interactive viewer (needs a display; prints nothing, so no --json)")
    gait_args(s)
    s.set_defaults(fn=cmd_view)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script."""
    args: argparse.Namespace | None = None
    try:
        args = build_parser().parse_args(
            _join_signed_directions(sys.argv[1:] if argv is None else argv)
        )
        return int(args.fn(args))
    except MartaInputError as e:
        print(f"error: {str(e).splitlines()[0] if str(e) else 'bad input'}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"\ninterrupted{_resume_hint(args)}", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    except OSError as e:
        if e.errno == errno.ENOSPC:  # an environment problem the user can fix
            print(f"error: no space left on the device ({e.filename or ''})", file=sys.stderr)
            return 2
        return _internal(e)
    except Exception as e:
        return _internal(e)


def _join_signed_directions(argv: list[str]) -> list[str]:
    """``--push-dir -x`` -> ``--push-dir=-x`` (argparse would read -x as an option)."""
    out: list[str] = []
    it = iter(argv)
    for a in it:
        if a == "--push-dir":
            nxt = next(it, None)
            out.append(a if nxt is None else f"{a}={nxt}")
        else:
            out.append(a)
    return out


def _resume_hint(args: argparse.Namespace | None) -> str:
    if args is None or args.fn not in (cmd_train, cmd_resume):
        return ""
    return f": resume with `marta resume {getattr(args, 'out', None) or args.dir}`"


def _internal(e: BaseException) -> int:
    """An internal failure: one line, exit 1 (MARTA_DEBUG=1 for the traceback)."""
    if os.environ.get("MARTA_DEBUG"):
        raise e
    print(
        f"error: internal failure: {type(e).__name__}: {e} (set MARTA_DEBUG=1 for the traceback)",
        file=sys.stderr,
    )
    return 1


if __name__ == "__main__":
    sys.exit(main())
