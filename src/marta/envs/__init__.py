"""Gymnasium environments. Importing this package registers them.

* ``MartaPIDTuning-v0`` → :class:`marta.envs.pid_tuning.PIDTuningEnv` (thesis §7.1.2).

Use ``import marta.envs`` then ``gymnasium.make("MartaPIDTuning-v0", reward_fn=...)``, or
``gymnasium.make("marta.envs:MartaPIDTuning-v0")`` which imports this package itself.
"""

from gymnasium.envs.registration import register, registry

PID_TUNING_ENV_ID = "MartaPIDTuning-v0"

# Registering an id twice only warns in gymnasium, but re-imports (reload, test runners)
# should stay silent, so register only once per process.
if PID_TUNING_ENV_ID not in registry:
    register(id=PID_TUNING_ENV_ID, entry_point="marta.envs.pid_tuning:PIDTuningEnv")

__all__ = ["PID_TUNING_ENV_ID"]
