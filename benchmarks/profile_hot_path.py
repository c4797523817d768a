"""Where a control step's time goes: physics vs sensors vs checks vs controller.

Runs the EXP-05 closed loop on the bench genome (`marta.bench.BENCH_GENOME`, it stays up)
and times every part of every control step with perf_counter, then prints the median per
step (medians ignore the steps where another process preempted us, so this works on a busy
machine). The loop below is `rollout.run_trial` + `Simulator.step` taken apart, part by part
in the same order (keep it in step with `Simulator.step`); the parts add up to the closed
loop's cost.

It then times the physics alone on that same trajectory (its targets replayed), three ways:
one ``mj_step(nstep=5)`` per control step (sensors evaluated in every physics step), the
Simulator's own stepping (sensors only in the last one), and ``mj_step(nstep=5)`` with the
robot standing still at home (what ``raw_steps_per_s`` of ``marta bench`` measures).

    .venv/bin/python benchmarks/profile_hot_path.py [--seconds 20] [--pyinstrument]

--pyinstrument additionally profiles the unmodified run_trial with pyinstrument (if
installed: .venv/bin/pip install pyinstrument) and prints its call tree.
"""

from __future__ import annotations

import argparse
import math
import time

import mujoco
import numpy as np

from marta.bench import BENCH_EXPERIMENT, BENCH_GENOME
from marta.control.tfs import genome_from_dict
from marta.experiments import get_experiment
from marta.rollout import make_controller, run_trial
from marta.sim import Simulator

# The same flag test as `Simulator.step` (this profiler mirrors its private parts on purpose).
_AUTORESET_OFF = int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
PARTS = ("controller", "checks_in", "physics", "checks_out", "sensors", "fall")


def breakdown(seconds: float, seed: int = 0) -> dict[str, float]:
    """Median µs per control step of each part of the closed loop."""
    exp = get_experiment(BENCH_EXPERIMENT)
    sim = Simulator(exp.sim_config())
    ctrl = make_controller(exp.controller, genome_from_dict(BENCH_GENOME), sim)
    state = sim.reset(seed)
    ctrl.reset(state)
    n = round(seconds / sim.config.ctrl_dt)
    times = np.zeros((n, len(PARTS)))
    pc = time.perf_counter
    with sim.reading_only(ctrl.reads):  # as run_trial's training loop
        _loop(sim, ctrl, state, n, times, pc)
    med = np.median(times, axis=0) * 1e6
    return dict(zip(PARTS, med.tolist(), strict=True))


def _loop(sim, ctrl, state, n, times, pc) -> None:
    for k in range(n):
        t0 = pc()
        targets = ctrl.act(state)
        t1 = pc()
        if targets.shape != (25,) or not math.isfinite(np.add.reduce(targets)):
            raise RuntimeError("bad targets")
        sim._ctrl_in[:] = targets
        t2 = pc()
        sim.step_physics()
        t3 = pc()
        if sim._warn_numbers.tolist() != sim._warn_all0:
            sim._check_divergence()
        elif sim._opt.disableflags & _AUTORESET_OFF and not math.isfinite(
            sim._qacc.dot(sim._zeros_nv)
        ):
            sim.diverged = "non-finite accelerations"
        t4 = pc()
        sim._read_sensors()
        t5 = pc()
        sim.fallen = sim.diverged is not None or (
            sim._xmat[sim._chest, 8] < sim._cos_fall or sim._xpos[sim._pelvis, 2] < sim._fall_height
        )
        t6 = pc()
        times[k] = (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4, t6 - t5)
        if sim.fallen:
            raise RuntimeError(f"the bench genome fell at {sim.time:.2f} s")
        state = sim.state


def physics_only(seconds: float, seed: int = 0) -> dict[str, float]:
    """Median µs per control step of the physics alone, on the closed loop's trajectory."""
    exp = get_experiment(BENCH_EXPERIMENT)
    sim = Simulator(exp.sim_config())
    r = run_trial(exp, genome_from_dict(BENCH_GENOME), seed, seconds, sim=sim, log=True)
    targets = r.log["targets"]
    m, d = sim.model, sim.data
    nstep = sim.config.substeps
    pc = time.perf_counter
    out = {}
    for name in ("mj_step(nstep)", "Simulator.step_physics"):
        sim.reset(seed)
        ts = np.zeros(len(targets))
        for k, row in enumerate(targets):
            d.ctrl[:] = row
            t0 = pc()
            if name == "Simulator.step_physics":
                sim.step_physics()
            else:
                mujoco.mj_step(m, d, nstep=nstep)
            ts[k] = pc() - t0
        out[name] = float(np.median(ts)) * 1e6
    mujoco.mj_resetDataKeyframe(m, d, sim.home_key)
    mujoco.mj_forward(m, d)
    d.ctrl[:] = sim.home_targets
    ts = np.zeros(len(targets))
    for k in range(len(targets)):
        t0 = pc()
        mujoco.mj_step(m, d, nstep=nstep)
        ts[k] = pc() - t0
    out["standing at home"] = float(np.median(ts)) * 1e6
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--pyinstrument", action="store_true")
    a = ap.parse_args()
    b = breakdown(a.seconds)
    phys = physics_only(a.seconds)
    python = sum(v for k, v in b.items() if k != "physics")
    total = python + b["physics"]
    print(f"EXP-05 closed loop, bench genome, {a.seconds:g} s: median per control step [us]")
    for k, v in b.items():
        print(f"  {k:11s} {v:8.2f}  ({100 * v / total:5.1f} %)")
    print(f"  {'python':11s} {python:8.2f}  (everything but the physics)")
    print(f"  {'total':11s} {total:8.2f}")
    print("physics alone on the same trajectory (targets replayed) [us per control step]:")
    for k, v in phys.items():
        print(f"  {k:20s} {v:8.2f}")
    own = phys["Simulator.step_physics"]
    print(f"python / physics                         = {python / own:.3f}")
    print(f"closed loop / its physics (same stepping) = {own / total:.3f}")
    print(f"closed loop / mj_step(nstep) same trajectory = {phys['mj_step(nstep)'] / total:.3f}")
    print(f"closed loop / standing at home (raw)     = {phys['standing at home'] / total:.3f}")
    if a.pyinstrument:
        try:
            from pyinstrument import Profiler
        except ImportError:
            print("pyinstrument is not installed: .venv/bin/pip install pyinstrument")
            return
        exp = get_experiment(BENCH_EXPERIMENT)
        sim = Simulator(exp.sim_config())
        g = genome_from_dict(BENCH_GENOME)
        with Profiler(interval=0.0001) as p:
            run_trial(exp, g, 0, a.seconds, sim=sim)
        print(p.output_text(unicode=False, color=False, show_all=False))


if __name__ == "__main__":
    main()
