"""The station as a gymnasium environment (docs/gym.md).

Importing this package registers ``sdp_drake/Station-v0`` (``gymnasium.make`` it, or make
``"sdp_drake.gym:sdp_drake/Station-v0"`` without importing first); it imports neither Drake nor
torch until an environment or a policy is made.
"""

from __future__ import annotations

from typing import Any

import gymnasium

ENV_ID = "sdp_drake/Station-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="sdp_drake.gym.env:StationEnv", nondeterministic=False)

_EXPORTS = {"StationEnv": "sdp_drake.gym.env", "ExpertPolicy": "sdp_drake.gym.policies",
            "CheckpointPolicy": "sdp_drake.gym.policies"}
__all__ = ["ENV_ID", *_EXPORTS]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        import importlib

        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
