"""Raw physics vs Simulator.step vs the EXP-05 closed loop of each workload, as ratios.

    .venv/bin/python benchmarks/step_rate.py [--seconds 15] [--repeats 7]

The loops run alternately (so load from other processes hits them alike) and the best of the
repetitions is kept. Rates are physics steps per second of CPU time of this thread: on a
shared machine CPU time leaves out the time other processes held the core.

* raw: mj_step(nstep=5) at `home` with constant ctrl, no Python per control step;
* sim.step: Simulator.step(home targets) (sensors, checks), i.e. a trivial controller;
* per workload (`marta.bench.WORKLOADS`): closed = rollout.run_trial with the EXP-05
  controller; replay = mj_step(nstep=5) replaying the closed loop's own targets, the physics
  of exactly that trajectory without the controller; replay_own = the same with the
  Simulator's stepping (sensors evaluated only in the last physics step of a period).

"standing" (clean sensors) has the raw loop's physics; "stepping" and "standing_noisy" carry
EXP-05's perturbations, whose moving targets make MuJoCo's solver iterate more, so their
physics alone is slower than raw: compare their closed loop with their own replay.
"""

import argparse

from marta.bench import hot_path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=15.0, help="simulated time per sample")
    ap.add_argument("--repeats", type=int, default=7)
    a = ap.parse_args()
    r = hot_path(a.seconds, a.repeats)
    raw = r["raw_steps_per_cpu_s"]
    print(
        f"raw      {raw:8.0f} steps/CPU-s, Newton iterations/step "
        f"{r['solver_iterations_per_step']['raw']:.2f}"
    )
    print(
        f"sim.step {r['sim_step_steps_per_cpu_s']:8.0f} steps/CPU-s, / raw "
        f"{r['sim_step_ratio']:.3f}"
    )
    head = (
        "workload",
        "closed",
        "replay",
        "closed/raw",
        "replay/raw",
        "closed/replay",
        "python us",
        "python %",
        "iter/step",
    )
    print(("{:15s}" + " {:>13s}" * (len(head) - 1)).format(*head))
    for name, w in r["workloads"].items():
        print(
            f"{name:15s} {w['closed_loop_steps_per_cpu_s']:13.0f} "
            f"{w['replay_steps_per_cpu_s']:13.0f} {w['ratio_to_raw']:13.3f} "
            f"{w['physics_ratio_to_raw']:13.3f} {w['ratio_same_trajectory']:13.3f} "
            f"{w['python_us_per_control_step']:13.1f} "
            f"{100 * w['python_fraction_of_physics']:13.1f} "
            f"{w['solver_iterations_per_step']:13.2f}"
        )
    print(f"closed_loop_ratio (standing, / raw) = {r['closed_loop_ratio']:.3f}")


if __name__ == "__main__":
    main()
