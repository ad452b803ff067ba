"""Learning to fly: Gymnasium environments of the trimmed flapping flight, with model-based and learned baselines.

.. code-block:: python

    import gymnasium as gym
    import ornithopter.envs                      # registers the Ornithopter/... ids
    env = gym.make("Ornithopter/LevelFlight-v0")
    policy = ornithopter.envs.make_policy("lqr", env)

Registered ids (docs/learning.md has their tables):

``Ornithopter/LevelFlight-v0``     hold the trimmed level flight from a perturbed start, calm air
``Ornithopter/AltitudeHold-v0``    follow an altitude change of 0.5–1.5 m in Dryden turbulence
``Ornithopter/HeadingHold-v0``     follow a heading change of 10–30° in Dryden turbulence
``Ornithopter/GustRejection-v0``   ride through a 1-cosine gust (0.5–1.5 m/s, mostly vertical)
``Ornithopter/Waypoints-v0``       fly through four waypoints 25 m apart in light turbulence

Needs the ``rl`` extra (Gymnasium); the baselines, the shipped learned policy included,
need NumPy only.
"""

from __future__ import annotations

import gymnasium as gym

from .core import OrnithopterEnv
from .evaluation import evaluate_policy
from .policies import make_policy
from .vector import OrnithopterVectorEnv

__all__ = ["OrnithopterEnv", "OrnithopterVectorEnv", "make_policy", "evaluate_policy", "ENV_IDS"]

#: Registered environment ids and their tasks.
ENV_IDS = {
    "Ornithopter/LevelFlight-v0": "level_flight",
    "Ornithopter/AltitudeHold-v0": "altitude_hold",
    "Ornithopter/HeadingHold-v0": "heading_hold",
    "Ornithopter/GustRejection-v0": "gust_rejection",
    "Ornithopter/Waypoints-v0": "waypoints",
}

for _id, _task in ENV_IDS.items():
    if _id not in gym.registry:
        gym.register(id=_id, entry_point="ornithopter.envs.core:OrnithopterEnv", kwargs={"task": _task},
                     vector_entry_point="ornithopter.envs.vector:OrnithopterVectorEnv")
