"""hetswarm's task and dynamics through the standard RL interfaces (docs/rl.md).

`SwarmEnv` (Gymnasium, registered as `hetswarm/Swarm-v0` when this package is imported),
`SwarmVectorEnv` (its batched version, `gymnasium.make_vec`), and `parallel_env` (PettingZoo). All
three run on the step API of `hetswarm.sim.step`. Needs the optional extra: pip install 'hetswarm[rl]'.
"""

from __future__ import annotations

try:
    import gymnasium
    import pettingzoo  # noqa: F401 - checked here, so that a missing extra is one clear line
except ImportError as exc:  # pragma: no cover - the rl extra is part of .[test]
    raise ImportError(f"hetswarm.envs needs the rl extra: pip install 'hetswarm[rl]' ({exc})") from None

from hetswarm.envs.gym_env import SwarmEnv, SwarmVectorEnv
from hetswarm.envs.parallel import SwarmParallelEnv, parallel_env

ENV_ID = "hetswarm/Swarm-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(
        id=ENV_ID,
        entry_point="hetswarm.envs.gym_env:SwarmEnv",
        vector_entry_point="hetswarm.envs.gym_env:SwarmVectorEnv",
        nondeterministic=False,  # §9: the same seed gives the same episode
    )

__all__ = ["ENV_ID", "SwarmEnv", "SwarmParallelEnv", "SwarmVectorEnv", "parallel_env"]
