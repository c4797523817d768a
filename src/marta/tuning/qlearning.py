"""Tabular Q-learning over a grid of PID gains (thesis §3.2.4, §7.1.2).

The thesis tunes the *Hip Pitch* (our ``waist_pitch``) PID with Q-learning: a state is the
gain triple (Kp, Ki, Kd), seven actions keep it or move one gain by one step (Kp ± 0.1,
Ki ± 0.001, Kd ± 0.1), with ε = 0.6, α = 0.1, γ = 0.9, starting from [3.6, 0.021, 2.5].
It leaves the rest open; the choices made here are:

* States are integer offsets from the start gains (``gains = start + offset · step``), so
  the table key is exact (no float round-off in dict keys) and the grid is unbounded except
  for gains ≥ 0 and optional maximum offsets (:class:`GainGrid`).
* Each episode starts at the start gains and takes ``steps_per_episode`` actions. The reward
  of a transition is ``reward(gains of the state reached)``, so "stay" re-scores the current
  state. The end of an episode is a time limit, not a terminal state, so the last update
  still bootstraps from ``max Q(s')``.
* Q starts at 0 for unseen states; ε-greedy with a constant ε breaks ties between equal
  Q-values at random.
* The answer is the best state *seen* by reward (the thesis reports one gain triple and no
  learning curve); the greedy-policy end point is reported alongside.
* The reward callable (higher is better) is called once per distinct state and cached,
  because the intended reward is a deterministic simulation of the robot (seconds each).
  Pass ``cache_rewards=False`` for a noisy reward that should be re-sampled on every visit.

The same MDP is exposed as a Gymnasium environment in :mod:`marta.envs.pid_tuning`.

The default reward :func:`synthetic_reward` is analytic and cheap (for tests and the default
environment). The robot's reward is plugged in by passing another callable (e.g. a function
from the robot tuning module that simulates the standing robot and scores trunk pitch).
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from marta.atomic import atomic_write_text
from marta.errors import MartaInputError
from marta.tuning.ziegler_nichols import PIDGains

#: Start gains of the thesis's Q-learning run (§7.1.2), waist pitch.
THESIS_START_GAINS = PIDGains(3.6, 0.021, 2.5)
#: Grid steps (Kp, Ki, Kd) of the thesis's actions (§7.1.2).
THESIS_STEPS: tuple[float, float, float] = (0.1, 0.001, 0.1)
#: Action table: change of the integer offset (Kp, Ki, Kd) for each of the 7 actions.
ACTIONS: tuple[tuple[int, int, int], ...] = (
    (0, 0, 0),
    (1, 0, 0),
    (-1, 0, 0),
    (0, 1, 0),
    (0, -1, 0),
    (0, 0, 1),
    (0, 0, -1),
)
ACTION_NAMES: tuple[str, ...] = ("stay", "kp+", "kp-", "ki+", "ki-", "kd+", "kd-")

State = tuple[int, int, int]
RewardFn = Callable[[PIDGains], float]


@dataclass(frozen=True)
class GainGrid:
    """The discrete gain lattice of the Q-learning MDP.

    A state is an integer offset ``(i, j, k)``; its gains are
    ``start + (i·step_kp, j·step_ki, k·step_kd)``. Offsets are clipped so that no gain goes
    below 0 and ``|offset| <= max_offsets`` per gain.

    Attributes:
        start: Gains of offset (0, 0, 0).
        steps: Grid step per gain (Kp, Ki, Kd) [gain units].
        max_offsets: Largest number of steps away from the start, per gain, in either
            direction.
    """

    start: PIDGains = THESIS_START_GAINS
    steps: tuple[float, float, float] = THESIS_STEPS
    max_offsets: tuple[int, int, int] = (30, 30, 30)

    def __post_init__(self) -> None:
        # Accept lists (e.g. from JSON/CLI) but store tuples so the grid stays hashable.
        object.__setattr__(self, "steps", tuple(float(v) for v in self.steps))
        object.__setattr__(self, "max_offsets", tuple(self.max_offsets))
        for name, v in zip(("kp", "ki", "kd"), self.start.as_tuple(), strict=True):
            if not (math.isfinite(v) and v >= 0.0):
                raise MartaInputError(f"start gain {name} must be finite and >= 0, got {v!r}")
        if len(self.steps) != 3 or not all(math.isfinite(s) and s > 0 for s in self.steps):
            raise MartaInputError(f"steps must be three finite numbers > 0, got {self.steps!r}")
        if len(self.max_offsets) != 3 or not all(int(m) >= 0 for m in self.max_offsets):
            raise MartaInputError(
                f"max_offsets must be three integers >= 0, got {self.max_offsets!r}"
            )

    @property
    def lower(self) -> State:
        """Smallest allowed offset per gain (gain ≥ 0 and within ``max_offsets``)."""
        # The small epsilon keeps e.g. 0.021/0.001 = 20.999999… from losing the last step.
        kp, ki, kd = (
            -min(int(m), int(math.floor(g / s + 1e-9)))
            for g, s, m in zip(self.start.as_tuple(), self.steps, self.max_offsets, strict=True)
        )
        return (kp, ki, kd)

    @property
    def upper(self) -> State:
        """Largest allowed offset per gain."""
        kp, ki, kd = (int(m) for m in self.max_offsets)
        return (kp, ki, kd)

    def clip(self, state: Sequence[int]) -> State:
        """Clip an offset triple into the allowed box."""
        lo, hi = self.lower, self.upper
        kp, ki, kd = (min(max(int(s), a), b) for s, a, b in zip(state, lo, hi, strict=True))
        return (kp, ki, kd)

    def move(self, state: State, action: int) -> State:
        """Offset reached from ``state`` by ``action`` (index into :data:`ACTIONS`)."""
        d = ACTIONS[action]
        return self.clip((state[0] + d[0], state[1] + d[1], state[2] + d[2]))

    def gains(self, state: Sequence[int]) -> PIDGains:
        """Gains of an offset triple, rounded to 12 decimals (drops float noise like 3.8000…03)."""
        vals = [
            max(0.0, round(g + int(i) * s, 12))
            for g, i, s in zip(self.start.as_tuple(), state, self.steps, strict=True)
        ]
        return PIDGains(*vals)

    def gain_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lowest and highest reachable gains ``(kp, ki, kd)`` as float64 arrays."""
        return (
            np.array(self.gains(self.lower).as_tuple(), dtype=np.float64),
            np.array(self.gains(self.upper).as_tuple(), dtype=np.float64),
        )


class RewardCache:
    """Reward lookup with optional memoisation per grid state.

    Attributes:
        evaluations: Number of calls made to the underlying reward function.
    """

    def __init__(self, reward: RewardFn, grid: GainGrid, enabled: bool = True) -> None:
        self._reward = reward
        self._grid = grid
        self._enabled = enabled
        self._cache: dict[State, float] = {}
        self.evaluations = 0

    def __call__(self, state: State) -> float:
        """Reward of ``state``; raises ``ValueError`` if the reward is not finite."""
        if self._enabled and state in self._cache:
            return self._cache[state]
        gains = self._grid.gains(state)
        value = float(self._reward(gains))
        self.evaluations += 1
        if not math.isfinite(value):
            # A NaN would silently poison every Q-value it reaches through bootstrapping.
            raise ValueError(
                f"reward must be finite, got {value!r} for {gains}; map falls or divergence "
                "to a finite penalty"
            )
        if self._enabled:
            self._cache[state] = value
        return value


class EpisodeRecord(NamedTuple):
    """One row of the learning curve."""

    episode: int
    ret: float
    best_reward: float
    gains: PIDGains


@dataclass
class QLearningResult:
    """Outcome of :func:`qlearning_tuning`.

    Attributes:
        best_gains: Gains of the best state seen (highest reward).
        best_reward: Reward of ``best_gains``.
        q_table_size: Number of states in the Q-table.
        episodes: Number of episodes run.
        curve: Per episode: ``(episode, return, best_reward_so_far, gains_at_end)``; the
            return is the undiscounted sum of the episode's rewards.
        greedy_gains: End point of a greedy (ε = 0) rollout of the learnt Q from the start.
        reward_evaluations: Calls made to the reward function (≤ distinct states when
            cached).
        q_table: The learnt table, ``{offset triple: array of 7 action values}``.
    """

    best_gains: PIDGains
    best_reward: float
    q_table_size: int
    episodes: int
    curve: list[EpisodeRecord]
    greedy_gains: PIDGains
    reward_evaluations: int
    q_table: dict[State, np.ndarray] = field(default_factory=dict, repr=False)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (the ``marta tune --method qlearning`` keys)."""
        out: dict[str, Any] = self.best_gains.to_dict()
        out.update(
            best_reward=self.best_reward,
            episodes=self.episodes,
            q_table_size=self.q_table_size,
            reward_evaluations=self.reward_evaluations,
            greedy=self.greedy_gains.to_dict(),
        )
        return out

    def save_curve_csv(self, path: str | os.PathLike[str]) -> Path:
        """Write the learning curve as CSV, atomically (temporary file, then rename).

        Columns: ``episode,return,best_reward,kp,ki,kd`` (gains at the end of the episode).

        Args:
            path: Destination file.

        Returns:
            The path written.
        """
        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(["episode", "return", "best_reward", "kp", "ki", "kd"])
        for r in self.curve:
            w.writerow(
                [r.episode, repr(r.ret), repr(r.best_reward), *map(repr, r.gains.as_tuple())]
            )
        dest = atomic_write_text(path, buf.getvalue())
        return dest


def _greedy(q: np.ndarray, rng: np.random.Generator) -> int:
    best = np.flatnonzero(q == q.max())
    return int(best[0] if best.size == 1 else rng.choice(best))


def qlearning_tuning(
    reward: RewardFn,
    *,
    start_gains: PIDGains | Sequence[float] = THESIS_START_GAINS,
    steps: tuple[float, float, float] = THESIS_STEPS,
    max_offsets: tuple[int, int, int] = (30, 30, 30),
    episodes: int = 100,
    steps_per_episode: int = 10,
    epsilon: float = 0.6,
    alpha: float = 0.1,
    gamma: float = 0.9,
    seed: int = 0,
    cache_rewards: bool = True,
    callback: Callable[[EpisodeRecord], None] | None = None,
) -> QLearningResult:
    """Tune PID gains with tabular ε-greedy Q-learning on the gain grid (thesis §7.1.2).

    Update rule (Sutton & Barto, eq. 6.8)::

        Q(s, a) ← Q(s, a) + α [r + γ max_a' Q(s', a') − Q(s, a)],   r = reward(gains(s')).

    Args:
        reward: ``reward(gains) -> float``, higher is better (e.g. minus a tracking error);
            must be finite.
        start_gains: Gains of the start state (thesis: 3.6, 0.021, 2.5).
        steps: Grid step per gain (Kp, Ki, Kd) (thesis: 0.1, 0.001, 0.1).
        max_offsets: Largest number of steps from the start per gain.
        episodes: Number of episodes (>= 1).
        steps_per_episode: Actions per episode (>= 1).
        epsilon: Probability of a random action (thesis: 0.6).
        alpha: Learning rate (thesis: 0.1).
        gamma: Discount rate (thesis: 0.9).
        seed: Seed of the ``numpy.random.default_rng`` that drives all choices.
        cache_rewards: Evaluate ``reward`` once per distinct state (right for a deterministic
            reward, and the robot simulation is seeded); ``False`` re-evaluates every visit.
        callback: Called with each episode's :class:`EpisodeRecord` after it ends (progress).

    Returns:
        The result; the same arguments and seed give the same result.

    Raises:
        MartaInputError: A setting out of range.
        ValueError: The reward returned a non-finite value.
    """
    if episodes < 1:
        raise MartaInputError(f"episodes must be >= 1, got {episodes!r}")
    if steps_per_episode < 1:
        raise MartaInputError(f"steps_per_episode must be >= 1, got {steps_per_episode!r}")
    for name, v in (("epsilon", epsilon), ("alpha", alpha), ("gamma", gamma)):
        if not 0.0 <= v <= 1.0:
            raise MartaInputError(f"{name} must be in [0, 1], got {v!r}")
    start = start_gains if isinstance(start_gains, PIDGains) else PIDGains(*start_gains)
    grid = GainGrid(start, steps, max_offsets)
    rng = np.random.default_rng(seed)
    score = RewardCache(reward, grid, cache_rewards)
    n_actions = len(ACTIONS)
    q_table: dict[State, np.ndarray] = {}

    def q_of(s: State) -> np.ndarray:
        row = q_table.get(s)
        if row is None:
            row = np.zeros(n_actions)
            q_table[s] = row
        return row

    origin: State = (0, 0, 0)
    best_state = origin
    best_reward = score(origin)
    curve: list[EpisodeRecord] = []
    for ep in range(episodes):
        s = origin
        ret = 0.0
        for _ in range(steps_per_episode):
            row = q_of(s)
            a = int(rng.integers(n_actions)) if rng.random() < epsilon else _greedy(row, rng)
            s2 = grid.move(s, a)
            r = score(s2)
            ret += r
            if r > best_reward:
                best_reward, best_state = r, s2
            row[a] += alpha * (r + gamma * float(q_of(s2).max()) - row[a])
            s = s2
        rec = EpisodeRecord(ep, ret, best_reward, grid.gains(s))
        curve.append(rec)
        if callback is not None:
            callback(rec)

    # Greedy rollout without randomness in the choice beyond tie-breaking, from the start.
    s = origin
    for _ in range(steps_per_episode):
        s = grid.move(s, _greedy(q_of(s), rng))
    return QLearningResult(
        best_gains=grid.gains(best_state),
        best_reward=best_reward,
        q_table_size=len(q_table),
        episodes=episodes,
        curve=curve,
        greedy_gains=grid.gains(s),
        reward_evaluations=score.evaluations,
        q_table=q_table,
    )


# --------------------------------------------------------------------------------------------
# Synthetic reward (default for tests and the Gymnasium environment)
# --------------------------------------------------------------------------------------------


def _h2_squared(nums: Sequence[Sequence[float]], den: Sequence[float]) -> list[float]:
    """∫₀^∞ g(t)² dt for strictly proper N(s)/D(s) sharing a stable denominator.

    Uses the controllability Gramian W of the controllable canonical realisation
    (A W + W Aᵀ + B Bᵀ = 0, solved as a Kronecker system) so that only numpy is needed and
    the value is exact instead of a time-truncated simulation.
    """
    d = np.asarray(den, dtype=float)
    a = d[1:] / d[0]
    n = a.size
    A = np.zeros((n, n))
    A[:-1, 1:] = np.eye(n - 1)
    A[-1, :] = -a[::-1]
    eye = np.eye(n)
    rhs = np.zeros((n, n))
    rhs[-1, -1] = 1.0
    W = np.linalg.solve(np.kron(eye, A) + np.kron(A, eye), -rhs.ravel()).reshape(n, n)
    out = []
    for num in nums:
        b = np.zeros(n)
        nn = np.asarray(num, dtype=float) / d[0]
        b[n - nn.size :] = nn
        c = b[::-1]  # C = [b0, b1, …] for the canonical form's state order
        out.append(float(c @ W @ c))
    return out


#: Parameters of :func:`synthetic_reward`'s plant and cost (normalised units).
SYNTHETIC_PLANT: dict[str, float] = {
    "inertia": 0.6,  # J, trunk inertia about the waist pitch axis
    "damping": 0.3,  # b, viscous damping
    "gravity_stiffness": 1.0,  # m g l, the toppling torque per radian of tilt
    "effort_weight": 0.1,  # ρ on ∫u² for the push
    "load_weight": 1e-4,  # w on ∫θ² for the constant load
    "max_cost": 100.0,  # cost assigned to unstable gains
}


def synthetic_cost(gains: PIDGains, **params: float) -> float:
    """Quadratic cost of a PID-balanced inverted pendulum (the default tuning task).

    Plant: the upper body balanced on the waist pitch joint, linearised about upright::

        J θ'' = m g l θ − b θ' + u + d,    u = −(kp θ + ki ∫θ dt + kd θ').

    Cost = ∫θ² dt for a unit impulse push d = δ(t) + ρ ∫u² dt for that push + w ∫θ² dt for a
    unit step load d = 1(t), evaluated exactly (infinite horizon) from the closed-loop
    transfer functions. Unstable gains (Routh–Hurwitz fails, ki = 0 included since the load is
    then never rejected) cost ``max_cost``. With the defaults in :data:`SYNTHETIC_PLANT` the
    optimum is near kp ≈ 4.34, ki ≈ 0.0316, kd ≈ 2.00 (ki* = √(w/ρ)), a few grid steps from
    the thesis's start gains; it is an illustration, not a model of the robot.

    Args:
        gains: PID gains.
        **params: Overrides of :data:`SYNTHETIC_PLANT` entries.

    Returns:
        The cost (lower is better), at most ``max_cost``.
    """
    p = {**SYNTHETIC_PLANT, **params}
    kp, ki, kd = gains.as_tuple()
    # Closed-loop characteristic polynomial J s³ + (b + kd) s² + (kp − mgl) s + ki.
    a0, a1, a2, a3 = p["inertia"], p["damping"] + kd, kp - p["gravity_stiffness"], ki
    if not (a0 > 0 and a1 > 0 and a2 > 0 and a3 > 0 and a1 * a2 > a0 * a3):
        return p["max_cost"]
    den = [a0, a1, a2, a3]
    push_theta, push_u, load_theta = _h2_squared([[1.0, 0.0], [kd, kp, ki], [1.0]], den)
    cost = push_theta + p["effort_weight"] * push_u + p["load_weight"] * load_theta
    return min(cost, p["max_cost"])


def synthetic_reward(gains: PIDGains) -> float:
    """Default reward: ``−synthetic_cost(gains)`` (cheap, deterministic, analytic).

    Used by :class:`marta.envs.pid_tuning.PIDTuningEnv` when no ``reward_fn`` is given and
    by the tests. The robot's reward is selected by passing a different callable, e.g.
    ``PIDTuningEnv(reward_fn=<robot waist-pitch reward>)``.

    Args:
        gains: PID gains.

    Returns:
        Reward (higher is better), in ``[−max_cost, 0)``.
    """
    return -synthetic_cost(gains)
