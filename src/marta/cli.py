"""The ``marta`` command (DESIGN.md §4).

Every command: ``--json`` prints one JSON object on stdout; progress goes to stderr; exit 0
ok, 2 bad input (one line ``error: ...`` on stderr, no traceback), 1 internal failure.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

from marta.errors import MartaInputError

SHIPPED_GAIT = Path(__file__).resolve().parent / "data" / "best_gait.json"


class _Parser(argparse.ArgumentParser):
    """argparse that reports bad arguments as one-line `MartaInputError`s (exit 2)."""

    def error(self, message: str) -> None:  # noqa: D102
        raise MartaInputError(f"{self.prog}: {message}")


def _out(args: argparse.Namespace, obj: dict, text: str | None = None) -> None:
    if getattr(args, "json", False) or text is None:
        print(json.dumps(obj, indent=None if getattr(args, "json", False) else 2))
    else:
        print(text)


def _positive(kind: type, name: str, minimum: float = 0.0, maximum: float = math.inf):
    def conv(s: str):
        try:
            v = kind(s)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{name} must be a {kind.__name__}, got {s!r}"
            ) from None
        if not (minimum <= v <= maximum) or (isinstance(v, float) and not math.isfinite(v)):
            raise argparse.ArgumentTypeError(f"{name} = {s} is outside [{minimum}, {maximum}]")
        return v

    return conv


# ------------------------------------------------------------------ info
def cmd_info(args: argparse.Namespace) -> int:
    """Robot facts from the model itself."""
    import mujoco
    import numpy as np

    from marta import robot
    from marta.sim import Simulator

    sim = Simulator()
    m, d = sim.model, sim.data
    mujoco.mj_forward(m, d)
    top = max(
        d.geom_xpos[i, 2] + _half_height(m, d, i) for i in range(m.ngeom) if m.geom_bodyid[i] != 0
    )
    sole = [i for i in range(m.ngeom) if m.geom(i).name in ("left_sole", "left_toe")]
    xs = []
    ys = []
    for i in sole:
        c = d.geom_xpos[i]
        s = m.geom_size[i]
        xs += [c[0] - s[0], c[0] + s[0]]
        ys += [c[1] - s[1], c[1] + s[1]]
    info = {
        "dof": m.nu,
        "joints": [m.actuator(i).name for i in range(m.nu)],
        "mass_kg": round(float(np.sum(m.body_mass)), 4),
        "height_m": round(float(top), 4),
        "foot": {"length_m": round(max(xs) - min(xs), 4), "width_m": round(max(ys) - min(ys), 4)},
        "actuators": {
            j: {
                "servo": robot.SERVO_OF[j].name,
                "max_torque_nm": float(m.actuator_forcerange[i, 1]),
                "max_speed_rad_s": round(
                    float(
                        m.actuator_forcerange[i, 1]
                        / m.dof_damping[m.jnt_dofadr[m.actuator_trnid[i, 0]]]
                    ),
                    3,
                ),
                "kp_nm_per_rad": float(m.actuator_gainprm[i, 0]),
                "range_rad": [float(x) for x in m.actuator_ctrlrange[i]],
            }
            for i, j in enumerate(robot.JOINTS)
        },
        "sensors": {
            "imu": list(robot.IMUS),
            "foot_force": {
                "left": robot.FOOT_FORCE_SENSORS_PER_FOOT,
                "right": robot.FOOT_FORCE_SENSORS_PER_FOOT,
            },
            "joint_encoders": m.nu,
        },
        "sim_dt_s": float(m.opt.timestep),
        "ctrl_dt_s": sim.config.ctrl_dt,
    }
    _out(args, info)
    return 0


def _half_height(m, d, i: int) -> float:
    import mujoco
    import numpy as np

    t = m.geom_type[i]
    s = m.geom_size[i]
    if t == mujoco.mjtGeom.mjGEOM_BOX:
        r = d.geom_xmat[i].reshape(3, 3)
        return float(np.abs(r[2]) @ s)
    if t == mujoco.mjtGeom.mjGEOM_SPHERE:
        return float(s[0])
    if t == mujoco.mjtGeom.mjGEOM_CAPSULE:
        r = d.geom_xmat[i].reshape(3, 3)
        return float(abs(r[2, 2]) * s[1] + s[0])
    return 0.0


# ------------------------------------------------------------------ stand
def cmd_stand(args: argparse.Namespace) -> int:
    """Stand at home (optionally pushed) and report the trunk's tilt."""
    import numpy as np

    from marta.experiments import get_experiment
    from marta.rollout import run_trial

    exp = get_experiment("EXP-01" if args.waist == "fixed" else "EXP-05")
    if args.gains:
        from marta.experiments import load_gains_file

        exp = exp.with_gains(load_gains_file(args.gains))
    push = None
    if args.push_n:
        vec = (args.push_n, 0.0, 0.0) if args.push_dir == "x" else (0.0, args.push_n, 0.0)
        if args.push_at >= args.seconds:
            raise MartaInputError(
                f"--push-at = {args.push_at} must be < --seconds = {args.seconds}"
            )
        push = (args.push_at, vec, 0.1)
    r = run_trial(exp, None, args.seed, args.seconds, log=True, push=push)
    tilt = r.log["tilt_deg"]
    drift = float(np.hypot(r.dx_m, r.dy_m))
    out = {
        "fell": r.fell,
        "seconds": r.time_s,
        "max_trunk_tilt_deg": round(float(tilt.max()), 4),
        "drift_m": round(drift, 5),
        "waist": args.waist,
        "seed": args.seed,
    }
    if push:
        out["push"] = {
            "force_n": args.push_n,
            "dir": args.push_dir,
            "at_s": args.push_at,
            "duration_s": 0.1,
        }
    _out(args, out)
    return 0


# ------------------------------------------------------------------ trajectory
def cmd_trajectory(args: argparse.Namespace) -> int:
    """The open-loop TFS outputs as the thesis writes them (CSV on stdout)."""
    from marta.control.tfs import load_genome, write_trajectory_csv

    g = load_genome(args.genome)
    write_trajectory_csv(g, args.seconds, sys.stdout, ctrl_dt=args.ctrl_dt)
    return 0


# ------------------------------------------------------------------ walk
def _resolve_gait(args: argparse.Namespace):
    """(genome, experiment) from --genome/--experiment/--gains or the shipped gait."""
    from marta.control.tfs import load_genome
    from marta.experiments import get_experiment, load_gains_file

    shipped = None
    if args.genome is None:
        if not SHIPPED_GAIT.exists():
            raise MartaInputError("no shipped gait in this build; pass --genome FILE")
        shipped = json.loads(SHIPPED_GAIT.read_text())
        genome = load_genome(SHIPPED_GAIT)
    else:
        genome = load_genome(args.genome)
    name = args.experiment or (shipped or {}).get("experiment") or _genome_experiment(args.genome)
    exp = get_experiment(name or "EXP-05")
    if shipped and not args.experiment and shipped.get("gains"):
        exp = exp.with_gains({k: tuple(v) for k, v in shipped["gains"].items()})
    if args.gains:
        exp = exp.with_gains(load_gains_file(args.gains))
    return genome, exp


def _genome_experiment(path: str | None) -> str | None:
    if path is None:
        return None
    try:
        d = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return d.get("experiment") if isinstance(d, dict) and "genome" in d else None


def cmd_walk(args: argparse.Namespace) -> int:
    """Run the gait for a few seeded, perturbed trials."""
    import numpy as np

    from marta.control.tfs import genome_to_dict
    from marta.rollout import run_trial, save_log, trial_seed, trial_stratum
    from marta.sim import Simulator

    genome, exp = _resolve_gait(args)
    sim = Simulator(exp.sim_config())
    trials = []
    first_log = None
    for i in range(args.trials):
        seed = trial_seed(args.seed, 0, i)
        r = run_trial(
            exp,
            genome,
            seed,
            args.seconds,
            sim=sim,
            log=(i == 0 and bool(args.video)),
            stratum=trial_stratum(args.seed, 0, i, args.trials),
        )
        if r.log is not None:
            first_log = r.log
        d = r.to_dict()
        trials.append(
            {
                k: d[k]
                for k in (
                    "seed",
                    "dx_m",
                    "dy_m",
                    "time_s",
                    "fell",
                    "fitness",
                    "perturbation",
                    "status",
                )
            }
        )
        print(
            f"trial {i + 1}/{args.trials}: dx {r.dx_m:+.2f} m, dy {r.dy_m:+.2f} m, "
            f"up {r.time_s:.1f} s{' (fell)' if r.fell else ''}",
            file=sys.stderr,
        )
    mean = {
        "dx_m": float(np.mean([t["dx_m"] for t in trials])),
        "dy_m": float(np.mean([t["dy_m"] for t in trials])),
        "abs_dy_m": float(np.mean([abs(t["dy_m"]) for t in trials])),
        "time_s": float(np.mean([t["time_s"] for t in trials])),
        "fell": float(np.mean([t["fell"] for t in trials])),
        "trials_up": int(sum(not t["fell"] for t in trials)),
        "fitness": {
            k: float(np.mean([t["fitness"][k] for t in trials])) for k in trials[0]["fitness"]
        },
    }
    out = {
        "experiment": exp.name,
        "genome": genome_to_dict(genome),
        "seconds": args.seconds,
        "trials": trials,
        "mean": mean,
    }
    if args.video:
        from marta.report.video import render_trial_video

        path = Path(args.video)
        render_trial_video(first_log, path, label=exp.name)
        save_log(first_log, path.with_suffix(".npz"))
        out["video"] = str(path)
    _out(args, out)
    return 0


# ------------------------------------------------------------------ experiments
def cmd_experiments(args: argparse.Namespace) -> int:
    """List the registry."""
    from marta.experiments import EXPERIMENTS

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
        for n, e in EXPERIMENTS.items()
    }
    if args.json:
        _out(args, {"experiments": rows})
    else:
        for n, r in rows.items():
            print(f"{n:8s} {r['fitness']}  {r['ankle']}  {r['description']}")
    return 0


# ------------------------------------------------------------------ train / resume
PRESETS = {
    "quick": {"population": 24, "generations": 10, "trials": 2, "seconds": 10.0},
    "thesis": {"population": 100, "generations": 80, "trials": 3, "seconds": 35.0},
}


def cmd_train(args: argparse.Namespace) -> int:
    """Learn a gait with the GA or CMA-ES into a run directory."""
    from marta.experiments import get_experiment, load_gains_file
    from marta.fitness import fitness_of
    from marta.runs import Run, TrainConfig

    exp = get_experiment(args.experiment)
    if args.gains:
        exp = exp.with_gains(load_gains_file(args.gains))
    preset = PRESETS.get(args.preset or "", {})
    fitness = args.fitness or exp.fitness
    fitness_of(fitness)
    cfg = TrainConfig(
        experiment=exp.to_dict(),
        optimizer=args.optimizer,
        fitness=fitness.upper(),
        population=args.population or preset.get("population", 100),
        generations=args.generations or preset.get("generations", 80),
        trials=args.trials or preset.get("trials", exp.trials),
        seconds=args.seconds or preset.get("seconds", exp.seconds),
        seed=args.seed,
        workers=args.workers,
        backend=args.backend,
        ray_address=args.ray_address,
        gains_file=str(args.gains) if args.gains else None,
    )
    if args.init_genome:
        cfg.optimizer_options.update(_init_options(args))
    elif args.sigma0 is not None:
        cfg.optimizer_options["sigma0"] = args.sigma0
    run = Run.create(args.out, cfg, force=args.force)
    return _train(run, args)


def _init_options(args: argparse.Namespace) -> dict:
    """Optimizer options that start the search from a given genome."""
    from marta.control.tfs import load_genome

    g = [float(x) for x in load_genome(args.init_genome)]
    if args.optimizer == "cma":
        return {"x0": g, "sigma0": args.sigma0 if args.sigma0 is not None else 0.05}
    if args.sigma0 is not None:
        raise MartaInputError("--sigma0 applies to --optimizer cma only")
    return {"initial_population": [g]}


def cmd_resume(args: argparse.Namespace) -> int:
    """Continue a run to exactly the result of an uninterrupted one."""
    from marta.runs import Run

    run = Run.open(args.dir, generations=args.generations)
    if args.workers is not None:
        run.config.workers = args.workers
    if args.backend is not None:
        run.config.backend = args.backend
    return _train(run, args)


def _train(run, args: argparse.Namespace) -> int:
    from marta.evaluators import make_evaluator

    cfg = run.config
    per_gen = len(run.optimizer.ask()) if not run.done else 0
    total = _planned_evaluations(cfg)
    print(
        f"training {cfg.experiment['name']} with {cfg.optimizer} ({cfg.fitness}), "
        f"{per_gen} genomes/generation, {cfg.trials} x {cfg.seconds:g} s trials, "
        f"{cfg.backend} backend -> {run.path}",
        file=sys.stderr,
    )
    bar = _progress_bar(total, run.next_id, quiet=getattr(args, "quiet", False))
    ev = make_evaluator(
        cfg.spec(), cfg.backend, cfg.workers, cfg.ray_address, progress=bar.update if bar else None
    )

    def on_gen(row: dict) -> None:
        if bar:
            bar.set_postfix_str(
                f"gen {row['generation']} best {float(row['best']):.2f} "
                f"mean {float(row['mean']):.2f}",
                refresh=True,
            )

    t0 = time.perf_counter()
    try:
        with ev:
            best = run.train(ev, on_gen)
    except KeyboardInterrupt:
        print(f"\ninterrupted: resume with `marta resume {run.path}`", file=sys.stderr)
        return 130
    finally:
        if bar:
            bar.close()
    out = {
        "out": str(run.path),
        "experiment": cfg.experiment["name"],
        "optimizer": cfg.optimizer,
        "fitness_name": cfg.fitness,
        "evaluations": run.next_id,
        "generations": len(run.history),
        "wall_seconds": round(time.perf_counter() - t0, 2),
        "best_fitness": best.get("fitness"),
        "best_genome": best.get("genome"),
        "best_mean": best.get("mean"),
    }
    _out(args, out, None if args.json else json.dumps(out, indent=2))
    return 0


def _planned_evaluations(cfg) -> int:
    if cfg.optimizer == "ga":
        return cfg.population + cfg.generations * round(0.8 * cfg.population + 1e-9)
    return cfg.population * cfg.generations


def _progress_bar(total: int, initial: int, quiet: bool = False):
    if quiet:
        return None
    from tqdm import tqdm

    return tqdm(
        total=total,
        initial=initial,
        unit="eval",
        file=sys.stderr,
        dynamic_ncols=True,
        mininterval=0.5,
        smoothing=0.1,
    )


# ------------------------------------------------------------------ tune
def cmd_tune(args: argparse.Namespace) -> int:
    """Tune a waist PID (Ziegler–Nichols or Q-learning) on the standing robot."""
    from marta.tuning.robot import tune

    result = tune(
        args.method,
        args.joint,
        episodes=args.episodes,
        seed=args.seed,
        out=args.out,
        progress=not args.json,
    )
    _out(args, result)
    return 0


# ------------------------------------------------------------------ report / compare
def cmd_report(args: argparse.Namespace) -> int:
    """Write DIR/report.html with its figures and the best individual's video."""
    from marta.report.build import build_report

    path = build_report(Path(args.dir), video=not args.no_video, seconds=args.seconds)
    _out(args, {"report": str(path)}, str(path))
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    """Compare several run directories (markdown table + compare.md/json/png)."""
    from marta.report.html import compare_runs, write_comparison

    dirs = [Path(d) for d in args.dirs]
    out_dir = Path(args.out) if args.out else dirs[0].parent
    md, rows = compare_runs(dirs)
    files = write_comparison(dirs, out_dir)
    if args.json:
        _out(args, {"runs": rows, "files": {k: str(v) for k, v in files.items()}})
    else:
        print(md)
    return 0


# ------------------------------------------------------------------ bench / view
def cmd_bench(args: argparse.Namespace) -> int:
    """Throughput: raw physics, closed loop, and evaluator scaling."""
    from marta.bench import run_bench

    res = run_bench(quick=args.quick, max_workers=args.workers, backends=args.backends)
    _out(args, res, None if args.json else json.dumps(res, indent=2))
    return 0


def cmd_view(args: argparse.Namespace) -> int:
    """Replay a gait in the interactive MuJoCo viewer with the controller running live."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise MartaInputError(
            "marta view needs a display (DISPLAY is not set); "
            "use `marta walk --video out.mp4` on a headless machine"
        )
    from marta.viewer import view

    genome, exp = _resolve_gait(args) if (args.genome or SHIPPED_GAIT.exists()) else (None, None)
    view(exp, genome, seconds=args.seconds, seed=args.seed)
    return 0


# ------------------------------------------------------------------ parser
def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    p = _Parser(
        prog="marta",
        description="Decoupled TFS + waist-PID walking for the Marta humanoid in MuJoCo.",
    )
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def json_flag(sp):
        sp.add_argument("--json", action="store_true", help="print one JSON object on stdout")

    pos_f = _positive(float, "value", 0.0)
    s = sub.add_parser("info", help="robot facts")
    json_flag(s)
    s.set_defaults(fn=cmd_info)

    s = sub.add_parser("stand", help="stand at home, optionally pushed")
    s.add_argument("--seconds", type=_positive(float, "--seconds", 0.01, 3600), default=10.0)
    s.add_argument("--waist", choices=("fixed", "pid"), default="fixed")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--gains", help="waist gains JSON (marta tune output)")
    s.add_argument(
        "--push-n",
        type=_positive(float, "--push-n", 0.0, 500.0),
        default=0.0,
        help="push force on the chest for 0.1 s [N]",
    )
    s.add_argument("--push-dir", choices=("x", "y"), default="x")
    s.add_argument("--push-at", type=pos_f, default=2.0, help="push start [s]")
    json_flag(s)
    s.set_defaults(fn=cmd_stand)

    s = sub.add_parser("trajectory", help="open-loop TFS outputs (thesis eq. 96-109) as CSV")
    s.add_argument("--genome", required=True)
    s.add_argument("--seconds", type=_positive(float, "--seconds", 0.01, 3600), default=6.0)
    s.add_argument("--ctrl-dt", type=_positive(float, "--ctrl-dt", 1e-4, 1.0), default=0.01)
    s.add_argument("--csv", action="store_true", help="CSV on stdout (the default)")
    s.set_defaults(fn=cmd_trajectory)

    def gait_args(sp, seconds: float):
        sp.add_argument("--genome", help="genome JSON (default: the shipped gait)")
        sp.add_argument("--experiment", help="experiment name (default: the gait's)")
        sp.add_argument("--gains", help="waist gains JSON")
        sp.add_argument(
            "--seconds", type=_positive(float, "--seconds", 0.01, 3600), default=seconds
        )
        sp.add_argument("--seed", type=int, default=0)

    s = sub.add_parser("walk", help="run a gait for seeded, perturbed trials")
    gait_args(s, 35.0)
    s.add_argument("--trials", type=_positive(int, "--trials", 1, 1000), default=3)
    s.add_argument("--video", help="write an MP4 of the first trial")
    json_flag(s)
    s.set_defaults(fn=cmd_walk)

    s = sub.add_parser("experiments", help="list the experiment registry")
    json_flag(s)
    s.set_defaults(fn=cmd_experiments)

    def train_exec(sp):
        sp.add_argument("--workers", type=_positive(int, "--workers", 1, 4096), default=None)
        sp.add_argument("--backend", choices=("serial", "process", "ray"), default=None)
        sp.add_argument("--ray-address", default=None)
        sp.add_argument("--quiet", action="store_true", help="no progress bar")
        json_flag(sp)

    s = sub.add_parser("train", help="learn a gait (GA or CMA-ES)")
    s.add_argument("--experiment", required=True)
    s.add_argument("--optimizer", choices=("ga", "cma"), default="ga")
    s.add_argument("--fitness", default=None, help="FF1..FF5 (default: the experiment's)")
    s.add_argument("--population", type=_positive(int, "--population", 2, 100000))
    s.add_argument("--generations", type=_positive(int, "--generations", 1, 100000))
    s.add_argument("--trials", type=_positive(int, "--trials", 1, 100))
    s.add_argument("--seconds", type=_positive(float, "--seconds", 0.1, 3600))
    s.add_argument("--seed", type=int, default=100)
    s.add_argument("--gains", help="waist gains JSON")
    s.add_argument("--preset", choices=tuple(PRESETS), help="quick: a demo-sized run")
    s.add_argument("--init-genome", help="start from this genome (CMA-ES: mean; GA: one member)")
    s.add_argument(
        "--sigma0",
        type=_positive(float, "--sigma0", 1e-4, 1.0),
        default=None,
        help="CMA-ES initial step in bound-normalised units (default 0.3; 0.05 with --init-genome)",
    )
    s.add_argument("--out", required=True)
    s.add_argument("--force", action="store_true", help="overwrite an existing --out")
    train_exec(s)
    s.set_defaults(fn=cmd_train, backend_default="process")

    s = sub.add_parser("resume", help="continue a run")
    s.add_argument("dir")
    s.add_argument("--generations", type=_positive(int, "--generations", 1, 100000))
    train_exec(s)
    s.set_defaults(fn=cmd_resume)

    s = sub.add_parser("tune", help="tune a waist PID")
    s.add_argument("--method", choices=("zn-ultimate", "zn-step", "qlearning"), required=True)
    s.add_argument(
        "--joint", choices=("waist_pitch", "waist_roll", "waist_yaw"), default="waist_pitch"
    )
    s.add_argument("--episodes", type=_positive(int, "--episodes", 1, 100000), default=20)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--out", help="write the gains JSON here")
    json_flag(s)
    s.set_defaults(fn=cmd_tune)

    s = sub.add_parser("report", help="HTML report of a run directory")
    s.add_argument("dir")
    s.add_argument("--no-video", action="store_true")
    s.add_argument("--seconds", type=_positive(float, "--seconds", 0.1, 3600), default=None)
    json_flag(s)
    s.set_defaults(fn=cmd_report)

    s = sub.add_parser("compare", help="compare run directories")
    s.add_argument("dirs", nargs="+")
    s.add_argument("--out", help="where compare.md/json/png go (default: beside the runs)")
    json_flag(s)
    s.set_defaults(fn=cmd_compare)

    s = sub.add_parser("bench", help="throughput benchmarks")
    s.add_argument("--quick", action="store_true")
    s.add_argument("--workers", type=_positive(int, "--workers", 1, 4096), default=None)
    s.add_argument("--backends", default="process,ray")
    json_flag(s)
    s.set_defaults(fn=cmd_bench)

    s = sub.add_parser("view", help="interactive viewer (needs a display)")
    gait_args(s, 35.0)
    s.set_defaults(fn=cmd_view)
    return p


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if getattr(args, "backend", "x") is None and args.fn is cmd_train:
            args.backend = "process"
        return args.fn(args)
    except MartaInputError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        return 0
    except Exception as e:  # an internal failure: one line, exit 1 (MARTA_DEBUG=1 for the trace)
        if os.environ.get("MARTA_DEBUG"):
            raise
        print(
            f"error: internal failure: {type(e).__name__}: {e} (set MARTA_DEBUG=1 for the "
            "traceback)",
            file=sys.stderr,
        )
        return 1


if __name__ == "__main__":
    sys.exit(main())
