"""Gymnasium environments of the thesis systems (needs the ``gym`` extra: ``pip install
.[gym]``). Importing this package registers:

- ``torch_ctrl/PendulumSwingUp-v0``: the pendulum swing-up of thesis chapter 5 (``envs.pendulum``);
- ``torch_ctrl/DockingLateral-v0``: the docking lateral loops y and z of chapter 7, the other
  loops PD (``envs.docking``); ``axes="y"`` or ``"z"`` for one axis.

``gymnasium.make(id, **kwargs)`` builds one environment; ``gymnasium.make_vec(id, num_envs,
vectorization_mode="vector_entry_point")`` builds the population-batched vector environment
(``AutoresetMode.SAME_STEP``).
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from torch_ctrl.envs.docking import DockingLateralEnv, DockingLateralVectorEnv
from torch_ctrl.envs.pendulum import PendulumSwingUpEnv, PendulumSwingUpVectorEnv

ENV_IDS = ("torch_ctrl/PendulumSwingUp-v0", "torch_ctrl/DockingLateral-v0")

_ENTRY = {
    ENV_IDS[0]: ("torch_ctrl.envs.pendulum:PendulumSwingUpEnv",
                 "torch_ctrl.envs.pendulum:PendulumSwingUpVectorEnv"),
    ENV_IDS[1]: ("torch_ctrl.envs.docking:DockingLateralEnv",
                 "torch_ctrl.envs.docking:DockingLateralVectorEnv"),
}

for _id, (_single, _vector) in _ENTRY.items():
    if _id not in registry:
        register(id=_id, entry_point=_single, vector_entry_point=_vector)

__all__ = ["ENV_IDS", "DockingLateralEnv", "DockingLateralVectorEnv", "PendulumSwingUpEnv",
           "PendulumSwingUpVectorEnv"]
