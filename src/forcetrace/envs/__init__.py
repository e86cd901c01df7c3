"""Gymnasium environments of forcetrace (``pip install forcetrace[gym]``).

Importing this package registers ``forcetrace/ContourTrace-v0``::

    import gymnasium
    import forcetrace.envs

    env = gymnasium.make("forcetrace/ContourTrace-v0", shape="square", profile="paper")
    observation, info = env.reset(seed=3)
    policy = forcetrace.envs.reference_policy(env)
    while True:
        observation, reward, terminated, truncated, info = env.step(policy(observation))
        if terminated or truncated:
            break

See `forcetrace.envs.contour_trace` for the observation, action, reward and episode end.
"""

from __future__ import annotations

from forcetrace.errors import ForcetraceError

try:
    import gymnasium
except ImportError as error:  # an optional extra
    raise ForcetraceError("forcetrace.envs needs Gymnasium: pip install 'forcetrace[gym]'") from error

from forcetrace.envs.contour_trace import MAX_STEP_M, PAPER_MOVES, ContourTraceEnv
from forcetrace.envs.policies import POLICIES, reference_policy

ENV_ID = "forcetrace/ContourTrace-v0"
"""The registered id of `ContourTraceEnv`."""

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="forcetrace.envs.contour_trace:ContourTraceEnv")

__all__ = ["ENV_ID", "MAX_STEP_M", "PAPER_MOVES", "POLICIES", "ContourTraceEnv", "reference_policy"]
