"""Configs written by older versions: how checkpoints and saved run configs from before a key
existed are still read (the experiment layer).

Pendulum runs from before the plant protocol (``task: pendulum``, ``env.name: pendulum``) read
as the ``ct`` task on the ``Pendulum`` plant they ran (``RENAMED_TASKS``).

``START_ONLY``: keys added after checkpoints were written that shape only the start a resume
replaces with the checkpoint's state, so a resume does not compare them (the older start keys,
``init.grid_points`` and the like, stay compared as they always were). ``LEGACY``: keys newer
than some runs, at the value those runs ran with.
"""

from __future__ import annotations

from omegaconf import DictConfig, OmegaConf

from torch_ctrl.config import flatten

START_ONLY = ("init.iterations", "init.model_gain")
LEGACY = {"init.iterations": 30, "init.model_gain": "zero",
          "policy.exploration.decay_time": None, "policy.action_cost": False,
          "learner.test_episodes": 1}
ONLY_WHEN = {"init.iterations": ("init.kind", "pd"),   # keys of a config that has them only
             "init.model_gain": ("init.kind", "pd"),   # where another key has this value
             "policy.action_cost": ("policy.name", "value_gradient"),
             "learner.test_episodes": ("learner.kind", "fvi")}
_LEGACY_FLAT = {k: "null" if v is None else v for k, v in LEGACY.items()}   # as ``flatten``
_MISSING = object()
RENAMED_TASKS = {"pendulum": ("ct", "torch_ctrl.systems.pendulum.Pendulum")}  # old: (task, plant)


def checkpoint_config(cfg: DictConfig, resumable: tuple[str, ...]) -> dict:
    """The flat config a checkpoint records and a resume must match: ``comparable``, without the
    keys starting with one of ``resumable`` (those a resume may change)."""
    return comparable({k: v for k, v in flatten(cfg).items() if not k.startswith(resumable)})


def comparable(config: dict) -> dict:
    """A flat checkpoint config as resumes compare it, whichever version wrote it: without the
    ``START_ONLY`` keys and without a ``LEGACY`` key at its legacy value."""
    renamed = RENAMED_TASKS.get(config.get("task"))
    if renamed is not None:
        config = {**{k: v for k, v in config.items() if k != "env.name"}, "task": renamed[0],
                  "env._target_": renamed[1]}
    return {k: v for k, v in config.items()
            if k not in START_ONLY and not (k in LEGACY and v == _LEGACY_FLAT[k])}


def with_legacy_defaults(cfg: DictConfig) -> DictConfig:
    """A run's saved config with the ``LEGACY`` keys it predates set to the value it ran with."""
    cfg = cfg.copy()
    renamed = RENAMED_TASKS.get(OmegaConf.select(cfg, "task"))
    if renamed is not None:
        cfg.task = renamed[0]
        env = OmegaConf.to_container(cfg.env)
        env.pop("name", None)
        cfg.env = {"_target_": renamed[1], **env}
    for key, value in LEGACY.items():
        parent = key.rsplit(".", 1)[0]
        absent = OmegaConf.select(cfg, key, default=_MISSING) is _MISSING
        when = ONLY_WHEN.get(key)
        applies = when is None or OmegaConf.select(cfg, when[0]) == when[1]
        if absent and applies and OmegaConf.select(cfg, parent) is not None:
            OmegaConf.update(cfg, key, value, force_add=True)
    return cfg
