"""The simulated robot, split by concern.

* `marta.sim.simulator`: the `Simulator` (MuJoCo model and data, stepping, fall detection);
* `marta.sim.randomization`: the seeded per-trial perturbations;
* `marta.sim.sensors`: the sensor model (encoder quantisation, IMU angles).

The names most callers need are re-exported here.
"""

from marta.sim.randomization import (
    ROBUST_PERTURBATION,
    Perturbation,
    PerturbationConfig,
    Stratum,
)
from marta.sim.sensors import ENCODER_RESOLUTION_RAD
from marta.sim.simulator import (
    MODEL_DIR,
    ROBOT_XML,
    SCENE_XML,
    TOE_MODES,
    SimConfig,
    Simulator,
    load_model,
)
from marta.types import RobotState, StateReads

__all__ = [
    "ENCODER_RESOLUTION_RAD",
    "MODEL_DIR",
    "ROBOT_XML",
    "ROBUST_PERTURBATION",
    "SCENE_XML",
    "TOE_MODES",
    "Perturbation",
    "PerturbationConfig",
    "RobotState",
    "SimConfig",
    "Simulator",
    "StateReads",
    "Stratum",
    "load_model",
]
