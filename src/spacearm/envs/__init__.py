"""Gymnasium environments (the ``[gym]`` extra): tracking and capture (2-D, 3-D).

``import spacearm`` registers them when gymnasium is installed (without
importing the environments themselves, nor gymnasium when it is absent):

* ``spacearm/Tracking-v0``: :class:`spacearm.envs.tracking.TrackingEnv`, and its
  vector environment :class:`spacearm.envs.vector.TrackingVectorEnv`
  (``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``);
* ``spacearm/Capture-v0``: :class:`spacearm.envs.capture.CaptureEnv`, and its
  vector environment :class:`spacearm.envs.vector.CaptureVectorEnv`;
* ``spacearm/Capture3D-v0``: :class:`spacearm.envs.capture3d.Capture3DEnv`
  (the 3-D grasp through contact), and its vector environment
  :class:`spacearm.envs.capture3d.Capture3DVectorEnv`.

See ``docs/envs.md``.
"""

from __future__ import annotations

import importlib.util

ENVS = {
    "spacearm/Tracking-v0": {
        "entry_point": "spacearm.envs.tracking:TrackingEnv",
        "vector_entry_point": "spacearm.envs.vector:TrackingVectorEnv",
    },
    "spacearm/Capture-v0": {
        "entry_point": "spacearm.envs.capture:CaptureEnv",
        "vector_entry_point": "spacearm.envs.vector:CaptureVectorEnv",
    },
    "spacearm/Capture3D-v0": {
        "entry_point": "spacearm.envs.capture3d:Capture3DEnv",
        "vector_entry_point": "spacearm.envs.capture3d:Capture3DVectorEnv",
    },
}


def register_envs() -> bool:
    """Register the environments with gymnasium; False when it is not installed."""
    if importlib.util.find_spec("gymnasium") is None:
        return False
    from gymnasium.envs.registration import register, registry

    for env_id, entry in ENVS.items():
        if env_id not in registry:
            register(id=env_id, disable_env_checker=False, **entry)
    return True


__all__ = ["ENVS", "register_envs"]
