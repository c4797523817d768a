"""Gymnasium environment for PID gain tuning: the thesis's §7.1.2 Q-learning MDP.

The MDP is the one :func:`marta.tuning.qlearning.qlearning_tuning` solves (same
:class:`~marta.tuning.qlearning.GainGrid` and action table), exposed so that other agents
(e.g. stable-baselines) can be tried on it. Registered as ``MartaPIDTuning-v0`` by
:mod:`marta.envs`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from marta.errors import MartaInputError
from marta.tuning.qlearning import (
    ACTION_NAMES,
    ACTIONS,
    THESIS_STEPS,
    GainGrid,
    RewardCache,
    RewardFn,
    State,
    synthetic_reward,
)
from marta.tuning.ziegler_nichols import PIDGains


class PIDTuningEnv(gym.Env[np.ndarray, np.int64]):
    """Move a PID gain triple on a grid and get the controller's score as reward.

    * Actions, ``Discrete(7)``: 0 stay, 1/2 Kp ± step, 3/4 Ki ± step, 5/6 Kd ± step
      (thesis steps 0.1, 0.001, 0.1); see :data:`~marta.tuning.qlearning.ACTION_NAMES`.
    * Observation, ``Box(3,) float32``: the current gains (kp, ki, kd); the bounds are the
      lowest and highest gains of the grid (gains ≥ 0, ``max_offsets`` steps from the start).
    * Reward: ``reward_fn(gains)`` of the state reached (higher is better), cached per grid
      state when ``cache_rewards`` (the default; the reward is meant to be a deterministic
      simulation).
    * Episode: starts at ``start_gains``; never terminates; truncates after ``max_steps``.

    Without ``reward_fn`` the reward is :func:`marta.tuning.qlearning.synthetic_reward` (an
    analytic PID-balanced inverted pendulum), so ``gymnasium.make("MartaPIDTuning-v0")`` works
    with no arguments and :func:`gymnasium.utils.env_checker.check_env` stays fast. The robot
    reward (:class:`marta.tuning.robot.RobotReward`: one pushed standing episode per new
    state) is selected with ``reward="robot"`` (and ``joint``),
    or by passing ``reward_fn=marta.tuning.robot.robot_reward(joint)``.

    Args:
        reward_fn: ``reward_fn(PIDGains) -> float``; ``None`` selects the ``reward`` option.
        start_gains: Start gains (kp, ki, kd). Default: the thesis's (3.6, 0.021, 2.5) for the
            synthetic reward; for ``reward="robot"`` the same gains in the continuous units of
            our PID, (3.6, 0.42 /s, 0.125 s) (`marta.control.waist.from_discrete`).
        max_steps: Actions per episode before truncation (>= 1).
        steps: Grid step per gain (Kp, Ki, Kd). Default: the thesis's (0.1, 0.001, 0.1) for the
            synthetic reward, (0.1, 0.02 /s, 0.005 s) (the same per 50 ms step) for the robot.
        max_offsets: Largest number of steps from the start per gain.
        cache_rewards: Memoise the reward per grid state.
        render_mode: Only ``None`` is supported (nothing to draw).
        reward: ``"synthetic"`` (default) or ``"robot"``; only used when ``reward_fn`` is None.
        joint: Waist DOF scored by ``reward="robot"``.
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        reward_fn: RewardFn | None = None,
        start_gains: Sequence[float] | PIDGains | None = None,
        max_steps: int = 10,
        steps: tuple[float, float, float] | None = None,
        max_offsets: tuple[int, int, int] = (30, 30, 30),
        cache_rewards: bool = True,
        render_mode: str | None = None,
        reward: str = "synthetic",
        joint: str = "waist_pitch",
    ) -> None:
        if max_steps < 1:
            raise MartaInputError(f"max_steps must be >= 1, got {max_steps!r}")
        if render_mode is not None:
            raise MartaInputError(f"render_mode must be None, got {render_mode!r}")
        if reward not in ("synthetic", "robot"):
            raise MartaInputError(f"reward must be 'synthetic' or 'robot', got {reward!r}")
        default_start, default_steps = (3.6, 0.021, 2.5), THESIS_STEPS
        if reward == "robot":
            # Imported here so the default environment never loads the simulator.
            from marta.tuning.robot import ROBOT_STEPS, THESIS_START_CONTINUOUS, robot_reward

            default_start, default_steps = THESIS_START_CONTINUOUS, ROBOT_STEPS
            if reward_fn is None:
                reward_fn = robot_reward(joint)
        if start_gains is None:
            start_gains = default_start
        start = start_gains if isinstance(start_gains, PIDGains) else PIDGains(*start_gains)
        self.grid = GainGrid(start, default_steps if steps is None else steps, max_offsets)
        self.reward_fn: RewardFn = synthetic_reward if reward_fn is None else reward_fn
        self._score = RewardCache(self.reward_fn, self.grid, cache_rewards)
        self.max_steps = int(max_steps)
        self.render_mode = render_mode
        self.action_space = spaces.Discrete(len(ACTIONS))
        low, high = self.grid.gain_bounds()
        self.observation_space = spaces.Box(
            low=low.astype(np.float32), high=high.astype(np.float32), dtype=np.float32
        )
        self._state: State = (0, 0, 0)
        self._t = 0

    @property
    def gains(self) -> PIDGains:
        """Current gains."""
        return self.grid.gains(self._state)

    @property
    def reward_evaluations(self) -> int:
        """Calls made to ``reward_fn`` so far (fewer than steps when cached)."""
        return self._score.evaluations

    def _obs(self) -> np.ndarray:
        return np.array(self.gains.as_tuple(), dtype=np.float32)

    def _info(self) -> dict[str, Any]:
        return {"state": self._state, "gains": self.gains.to_dict(), "t": self._t}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Return to the start gains.

        Args:
            seed: Seeds ``self.np_random`` (the MDP itself is deterministic).
            options: Unused.

        Returns:
            ``(observation, info)``; info holds the grid ``state`` offsets, ``gains`` and
            step count ``t``.
        """
        super().reset(seed=seed)
        self._state = (0, 0, 0)
        self._t = 0
        return self._obs(), self._info()

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Apply one gain change.

        Args:
            action: Index into the action table, ``0 <= action < 7``.

        Returns:
            ``(observation, reward, terminated=False, truncated, info)``; info also holds the
            ``action`` name.
        """
        a = int(action)
        if not self.action_space.contains(np.int64(a)):
            raise MartaInputError(f"action must be an integer in [0, 6], got {action!r}")
        self._state = self.grid.move(self._state, a)
        self._t += 1
        reward = self._score(self._state)
        info = self._info()
        info["action"] = ACTION_NAMES[a]
        return self._obs(), float(reward), False, self._t >= self.max_steps, info
