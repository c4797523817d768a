"""`marta view`: the interactive MuJoCo viewer with the decoupled controller running live."""

from __future__ import annotations

import time

from marta.errors import MartaInputError
from marta.experiments import Experiment, get_experiment
from marta.rollout import make_controller
from marta.sim import Simulator


def view(experiment: Experiment | None, genome, seconds: float = 35.0, seed: int = 0) -> None:
    """Open a window and run the gait in real time until it is closed or `seconds` pass."""
    try:
        import mujoco.viewer
    except ImportError as e:  # pragma: no cover - depends on the platform's GUI stack
        raise MartaInputError(f"the MuJoCo viewer is unavailable: {e}") from None
    exp = experiment or get_experiment("EXP-05")
    sim = Simulator(exp.sim_config())
    ctrl = make_controller(exp.controller, genome, sim)
    state = sim.reset(seed)
    ctrl.reset(state)
    dt = sim.config.ctrl_dt
    with mujoco.viewer.launch_passive(sim.model, sim.data) as v:
        wall0 = time.perf_counter()
        while v.is_running() and sim.time < seconds and not sim.fallen:
            state = sim.step(ctrl.act(state))
            v.sync()
            lag = sim.time - (time.perf_counter() - wall0)
            if lag > 0:
                time.sleep(min(lag, dt))
