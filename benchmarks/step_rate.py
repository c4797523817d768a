"""Raw physics vs Simulator.step (trivial controller) vs the EXP-05 closed loop, as ratios.

    .venv/bin/python benchmarks/step_rate.py [--seconds 15] [--repeats 7]

The four loops run alternately (so load from other processes hits them alike) and the best
of the repetitions is kept. Rates are physics steps per second of CPU time of this thread
(wall-clock rates are printed beside them): on a shared machine CPU time leaves out the time
other processes held the core.

* raw: mj_step(nstep=5) at `home` with constant ctrl, no Python per control step;
* sim.step: Simulator.step(home targets) (sensors, checks), i.e. a trivial controller;
* closed loop: rollout.run_trial with the EXP-05 controller on marta.bench.BENCH_GENOME,
  which stays up (checked);
* replay: mj_step(nstep=5) replaying the closed loop's own targets: the physics of exactly
  that trajectory, which costs more than standing still at home because the moving targets
  make MuJoCo's solver iterate more.
"""

import argparse

from marta.bench import hot_path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=15.0, help="simulated time per sample")
    ap.add_argument("--repeats", type=int, default=7)
    a = ap.parse_args()
    r = hot_path(a.seconds, a.repeats)
    print(f"{'loop':12s} {'steps/CPU-s':>12s} {'steps/s wall':>13s} {'/ raw':>7s}")
    raw = r["raw_steps_per_cpu_s"]
    for name, key in (
        ("raw", "raw"),
        ("sim.step", "sim_step"),
        ("closed loop", "closed_loop"),
        ("replay", "replay"),
    ):
        cpu = r[f"{key}_steps_per_cpu_s"]
        print(f"{name:12s} {cpu:12.0f} {r[f'{key}_steps_per_s']:13.0f} {cpu / raw:7.3f}")
    print(f"Simulator.step / raw            = {r['sim_step_ratio']:.3f}")
    print(f"closed loop / raw               = {r['closed_loop_ratio']:.3f}")
    print(f"closed loop / replay (same run) = {r['closed_loop_ratio_same_trajectory']:.3f}")
    print(
        f"Python per control step         = {r['python_us_per_control_step']:.1f} us "
        f"({100 * r['python_fraction_of_physics']:.1f} % of its physics, "
        f"{r['physics_us_per_control_step']:.1f} us)"
    )
    it = r["solver_iterations_per_step"]
    print(f"solver iterations / step: raw {it['raw']:.2f}, closed loop {it['closed_loop']:.2f}")


if __name__ == "__main__":
    main()
