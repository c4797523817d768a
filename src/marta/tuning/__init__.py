"""Controller tuning: Ziegler–Nichols (thesis §3.1.2.1, §7.1.1) and Q-learning (§7.1.2).

Everything here is plant-agnostic: procedures take callables that simulate a closed loop or
score a gain triple, so the robot plugs in without this package importing the simulator.
The robot plants, the robot reward and ``marta tune`` live in :mod:`marta.tuning.robot`,
which is imported on its own (``from marta.tuning.robot import tune``) for that reason.
"""

from marta.tuning.qlearning import (
    ACTION_NAMES,
    ACTIONS,
    THESIS_START_GAINS,
    THESIS_STEPS,
    EpisodeRecord,
    GainGrid,
    QLearningResult,
    qlearning_tuning,
    synthetic_cost,
    synthetic_reward,
)
from marta.tuning.ziegler_nichols import (
    OscillationInfo,
    OscillationSample,
    PIDGains,
    StepResult,
    UltimateResult,
    classify_oscillation,
    find_ultimate_gain,
    fit_step_response,
    step_response_tuning,
    zn_step_rule,
    zn_ultimate_rule,
)

__all__ = [
    "ACTIONS",
    "ACTION_NAMES",
    "THESIS_START_GAINS",
    "THESIS_STEPS",
    "EpisodeRecord",
    "GainGrid",
    "OscillationInfo",
    "OscillationSample",
    "PIDGains",
    "QLearningResult",
    "StepResult",
    "UltimateResult",
    "classify_oscillation",
    "find_ultimate_gain",
    "fit_step_response",
    "qlearning_tuning",
    "step_response_tuning",
    "synthetic_cost",
    "synthetic_reward",
    "zn_step_rule",
    "zn_ultimate_rule",
]
