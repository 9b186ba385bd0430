"""A Gymnasium environment as a plant (docs/gym.md): ``env=gym env.id=<id>``.

The learner's state is the observation, or a declared map from it (``state``): each state
dimension is an observation entry ``{obs: k}`` or an angle ``{cos: k, sin: l}``, recovered as
``atan2(obs[l], obs[k])``, periodic, and kept unwrapped along a trial (so that the learned model's
``(x(t) - x(t - dt)) / dt`` never sees a jump of ``2 pi``; the approximators wrap it). Dict
observations (DeepMind Control through shimmy) are flattened first, in the space's key order.

The covered region is the observation space's bounds where finite (an angle: ``[-pi, pi)``),
else ``state_low``/``state_high`` from the preset or the command line; ``dt`` is the
environment's own step (``env.unwrapped.dt``, else ``1 / metadata["render_fps"]``) unless given.
The learner acts in ``[-1, 1]^m`` (``u_max = 1``), scaled affinely onto the action space's box.
The reward rate is the step reward over ``dt`` (so ``rate * dt`` sums to Gymnasium's return).

Trial ends (docs/architecture.md#how-a-trial-ends): ``terminated`` is terminated, its reward the
step's own one-off reward ``R`` (the TD error ``(R - V(x)) / dt``); ``truncated`` restarts without
a terminal update. Resets go through the vector environment's ``AutoresetMode.SAME_STEP``: the
observation returned at an end is already the next trial's start.

Presets per id (``gym_presets.yaml`` beside this module) give the state map, region, the return
that counts as a success and the model that works; a key given explicitly wins over its preset.
For figures and replays the preset ids also have their observation entries' names, their
action's name, unit and gear, their limits and their drawing (``OBSERVATION_NAMES``,
``ACTION_NAMES``, ``OBSERVATION_LIMITS``, ``REPLAYS``; ``GymPlant.labels``, ``action_label``,
``state_limits``, ``replay``); other ids get names from a dict observation's keys or indices.
"""

from __future__ import annotations

import contextlib
import copy
import functools
import logging
import math
import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import torch
import yaml

from torch_ctrl.errors import ConfigError
from torch_ctrl.systems.plant import wrap
from torch_ctrl.systems.transition import Transition

PRESETS = Path(__file__).with_name("gym_presets.yaml")
TEST_SEED = 1_000_000      # the fixed start of a test trial: every copy reset with this seed
KEYS = ("state", "state_low", "state_high", "dt", "success_return", "max_episode_steps",
        "design")
# the observation entries' names of the preset ids, from each environment's documentation (an
# angle's pair is "cos <name>", "sin <name>"); other ids are named by their dict keys or index
OBSERVATION_NAMES = {
    "Pendulum-v1": ("cos theta", "sin theta", "omega [rad/s]"),
    "MountainCarContinuous-v0": ("position", "velocity"),
    "dm_control/cartpole-swingup-v0": ("x [m]", "cos theta", "sin theta", "v [m/s]",
                                       "omega [rad/s]"),
    "dm_control/pendulum-swingup-v0": ("cos theta", "sin theta", "omega [rad/s]"),
}
# what the action of a preset id moves: (name, unit, its amount per unit of the action space's
# entry: the MuJoCo actuator's gear), from each environment's documentation or model
ACTION_NAMES = {"Pendulum-v1": ("torque", "N m", 1.0),
                "MountainCarContinuous-v0": ("force", "", 1.0),
                "dm_control/cartpole-swingup-v0": ("force", "N", 10.0),     # cartpole.xml's gear
                "dm_control/pendulum-swingup-v0": ("torque", "N m", 1.0)}
# limits of observation entries where an environment has them (cartpole.xml: the slider's range)
OBSERVATION_LIMITS = {"dm_control/cartpole-swingup-v0": {0: (-1.8, 1.8)}}
# the replay GIF's drawing of a preset id (torch_ctrl.viz.replay), its parts named by observation
# entry (an angle by its cos entry); the pole's drawn length in m (cartpole.xml's 1 m)
REPLAYS = {"Pendulum-v1": {"kind": "pendulum", "angle": 0},
           "dm_control/pendulum-swingup-v0": {"kind": "pendulum", "angle": 0},
           "dm_control/cartpole-swingup-v0": {"kind": "cartpole", "position": 0, "angle": 1,
                                              "pole": 1.0}}


def presets() -> dict[str, dict]:
    """The presets by Gymnasium id (``gym_presets.yaml``), a copy the caller may change."""
    return copy.deepcopy(_preset_table())


@functools.cache
def _preset_table() -> dict[str, dict]:
    """``gym_presets.yaml``, read once per process (a YAML parse is most of a plant's build)."""
    return yaml.safe_load(PRESETS.read_text())


def _plain(v):
    """``v`` as plain Python containers (Hydra hands lists and dicts as its own types)."""
    if isinstance(v, Mapping):
        return {str(k): _plain(e) for k, e in v.items()}
    if isinstance(v, Sequence) and not isinstance(v, str):
        return [_plain(e) for e in v]
    return v


def _import_for(env_id: str) -> None:
    """Register the namespace ``env_id`` lives in (``dm_control/...``: shimmy, the dmc extra)."""
    if env_id.startswith("dm_control/"):
        os.environ.setdefault("MUJOCO_GL", "disable")    # no renderer: no display warnings
        try:
            _import_shimmy()
        except ImportError as exc:
            raise ConfigError(f"env.id={env_id}: DeepMind Control needs shimmy and dm_control: "
                              f"pip install -e '.[dmc]' (docs/gym.md)") from exc


def _import_shimmy() -> None:
    """Import shimmy (which registers the ``dm_control/`` ids with Gymnasium), leaving the
    process's streams and logging as they were.

    dm_control logs through ``absl.logging``, whose handler is made at its import, bound to the
    ``sys.stderr`` of that moment; closing the handler closes that stream unless it is then one
    of ``sys.stderr``/``sys.stdout``, their originals or a terminal. Every
    ``logging.config.dictConfig`` closes every handler made so far, absl's too (attached to no
    logger): Hydra's, at each ``train.main()`` and each job of a sweep. Imported during a run,
    whose ``sys.stderr`` is train.py's ``ConsoleLog`` (or pytest's capture), the handler held
    that wrapper, and the next logging setup closed it, and with it the process's stderr where
    that was not a terminal (a sweep's second job lost its error line and exited 1; a test's
    ``train.main()`` after a dmc validation in the same process closed pytest's capture file).
    So absl.logging is imported with ``sys.stderr`` the process's own stream, which its handler
    never closes. dm_control's INFO lines at import (the OpenGL
    backend, MuJoCo's version) are kept out of the run's log for the import only: the ``absl``
    logger's level is restored after it."""
    own = sys.__stderr__
    with contextlib.redirect_stderr(own) if own is not None else contextlib.nullcontext():
        import absl.logging  # noqa: F401  (before getLogger("absl"): absl's own logger class)
    logger = logging.getLogger("absl")
    level = logger.level
    logger.setLevel(max(level, logging.WARNING))
    try:
        import shimmy  # noqa: F401
    finally:
        logger.setLevel(level)


def make_env(env_id: str, max_episode_steps: int | None = None):
    """One copy of ``env_id`` (its time limit ``max_episode_steps`` where given), its
    observation flattened where it is a dict."""
    import gymnasium as gym
    from gymnasium.wrappers import FlattenObservation
    _import_for(env_id)
    try:
        env = gym.make(env_id, max_episode_steps=max_episode_steps)
    except gym.error.Error as exc:
        raise ConfigError(f"env.id={env_id}: not a Gymnasium environment here ({exc})") from exc
    if isinstance(env.observation_space, gym.spaces.Dict):
        env = FlattenObservation(env)
    return env


def _observation_names(env_id: str, env) -> tuple[str, ...]:
    """Names of the flattened observation's entries: the preset id's documented ones, else a
    dict observation's keys with their index (``position[0]``), else ``obs[k]``."""
    import gymnasium as gym
    size = int(env.observation_space.shape[0])
    known = OBSERVATION_NAMES.get(env_id)
    if known is not None and len(known) == size:
        return known
    inner = getattr(env, "env", None)
    space = getattr(inner, "observation_space", None)
    if isinstance(space, gym.spaces.Dict):
        names = [f"{key}[{i}]" for key, sub in space.spaces.items()
                 for i in range(int(np.prod(sub.shape)))]
        if len(names) == size:
            return tuple(names)
    return tuple(f"obs[{k}]" for k in range(size))


class GymPlant:
    """The plant protocol over a Gymnasium id (module docstring). No ``f``: it trains with a
    learned model only (``model=affine | nrbf | mlp``)."""

    RULES = {"id": "own", **{key: "own" for key in KEYS}}
    goal_name = "return"            # a trial's Gymnasium return; success: >= success_return
    goal_unit = ""
    u_max = 1.0
    random_start = True             # every trial starts where the environment's reset puts it
    resumable = False               # an environment's state cannot be saved mid-trial
    not_resumable = ("a Gymnasium environment cannot be saved mid-trial, so a checkpoint of "
                     "it cannot be continued; start a new run (docs/gym.md, resume)")

    def __init__(self, id: str, state=None, state_low=None, state_high=None, dt=None,
                 success_return=None, max_episode_steps=None, design=None) -> None:
        if not isinstance(id, str) or not id:
            raise ConfigError("env.id is required: a Gymnasium id, env.id=Pendulum-v1 "
                              "(presets: docs/gym.md)")
        preset = presets().get(id, {})
        given = {"state": state, "state_low": state_low, "state_high": state_high, "dt": dt,
                 "success_return": success_return, "design": design}
        cfg = {k: _plain(v if v is not None else preset.get(k)) for k, v in given.items()}
        if design is None and (state is not None or dt is not None):
            cfg["design"] = None     # the preset's design is of the preset's state map and step
        self.id = id
        if max_episode_steps is not None and not (
                isinstance(max_episode_steps, int) and not isinstance(max_episode_steps, bool)
                and max_episode_steps > 0):
            raise ConfigError(f"env.max_episode_steps={max_episode_steps!r}: an integer > 0 "
                              f"(a time limit of that many steps), or null: the id's own")
        self.max_episode_steps = max_episode_steps
        self.model = preset.get("model")     # the learned model the preset recommends
        env = make_env(id, max_episode_steps)
        try:
            self._setup(env, cfg)
        finally:
            env.close()

    def _setup(self, env, cfg: dict) -> None:
        import gymnasium as gym
        spec = getattr(env, "spec", None)
        self.episode_steps = getattr(spec, "max_episode_steps", None)   # its time limit, steps
        obs, act = env.observation_space, env.action_space
        if not (isinstance(obs, gym.spaces.Box) and len(obs.shape) == 1):
            raise ConfigError(f"env.id={self.id}: its observations are {obs}, not a flat box "
                              f"(images and nested spaces do not apply; docs/gym.md)")
        if not (isinstance(act, gym.spaces.Box) and len(act.shape) == 1
                and np.isfinite(act.low).all() and np.isfinite(act.high).all()):
            raise ConfigError(f"env.id={self.id}: its actions are {act}, not a bounded box "
                              f"(the learner's actions are continuous; docs/gym.md)")
        self.obs_dim, self.action_dim = int(obs.shape[0]), int(act.shape[0])
        self.observation_names = _observation_names(self.id, env)
        self.act_low, self.act_high = act.low.astype(np.float64), act.high.astype(np.float64)
        self.state_map = self._state_map(cfg["state"])
        self.state_dim = len(self.state_map)
        self.periodic = tuple("cos" in e for e in self.state_map)
        self._region(obs, cfg["state_low"], cfg["state_high"])
        self.dt = self._dt(env, cfg["dt"])
        sr = cfg["success_return"]
        if sr is None:
            raise ConfigError(f"env.success_return is required for env.id={self.id} (no preset "
                              f"gives it): the return that counts as a successful trial")
        if not isinstance(sr, (int, float)) or isinstance(sr, bool) or not math.isfinite(sr):
            raise ConfigError(f"env.success_return={sr!r}: a finite number")
        self.success_time = float(sr)       # the protocol's name: the goal metric's threshold
        self.success_return = float(sr)
        self.design = self._design(cfg["design"])

    def _design(self, target):
        """The design model ``env.design`` names (``module.Class``, made with no arguments), for
        ``init=lqr`` only: its ``f``, ``reward`` (a rate) and ``goal_state`` in this plant's
        ``state_dim``, ``action_dim`` and ``periodic`` (and ``dt``, where it has one); ``None``
        where neither names one, and the preset's is dropped where ``env.state`` or ``env.dt``
        is given (it is of the preset's state map and step)."""
        if target is None or target == "none":
            return None
        from hydra.utils import get_class
        if not (isinstance(target, str) and "." in target):
            raise ConfigError(f"env.design={target!r}: a design model's class, module.Class, "
                              f"or none (no design; docs/gym.md, the LQR start)")
        try:
            model = get_class(target)()
        except Exception as exc:      # hydra wraps import failures of every kind
            raise ConfigError(f"env.design={target}: cannot make the design model ({exc})") \
                from exc

        def misfit(key: str, theirs, why: str = "") -> ConfigError:
            return ConfigError(f"env.design={target}: its {key} is {theirs!r}, the plant's "
                               f"(env.id={self.id}) {getattr(self, key)!r}{why}: a design model is "
                               f"of this state map, action and step (env.design=none: no design)")

        for key in ("state_dim", "action_dim", "periodic"):
            if not hasattr(model, key):
                raise ConfigError(f"env.design={target}: a design model needs {key} (and f, "
                                  f"reward, goal_state; docs/gym.md, the LQR start)")
        for key in ("state_dim", "action_dim"):
            if getattr(model, key) != getattr(self, key):
                raise misfit(key, getattr(model, key))
        theirs = model.periodic
        if not (isinstance(theirs, (tuple, list)) and tuple(theirs) == self.periodic):
            raise misfit("periodic", theirs)
        dt = getattr(model, "dt", self.dt)
        if not (isinstance(dt, (int, float)) and math.isclose(dt, self.dt, rel_tol=1e-9)):
            raise misfit("dt", dt, " (its reward is a rate per step)")
        return model

    def _state_map(self, state) -> list[dict]:
        """The state map, checked: ``None`` is the observation itself."""
        if state is None:
            return [{"obs": k} for k in range(self.obs_dim)]
        if not isinstance(state, list) or not state:
            raise ConfigError(f"env.state={state!r}: a list of {{obs: k}} or {{cos: k, sin: l}}, "
                              f"one per state dimension (docs/gym.md)")
        for j, e in enumerate(state):
            ok = isinstance(e, dict) and set(e) in ({"obs"}, {"cos", "sin"}) and all(
                isinstance(k, int) and not isinstance(k, bool) and 0 <= k < self.obs_dim
                for k in e.values())
            if not ok:
                raise ConfigError(f"env.state[{j}]={e!r}: {{obs: k}} or {{cos: k, sin: l}} with "
                                  f"indices of the observation (0 to {self.obs_dim - 1}; "
                                  f"env.id={self.id})")
        return state

    def _region(self, obs, low, high) -> None:
        """``state_low``/``state_high``: given, else the observation space's bounds."""
        for key, v in (("state_low", low), ("state_high", high)):
            if v is not None and not (isinstance(v, list) and len(v) == self.state_dim and all(
                    isinstance(e, (int, float)) and not isinstance(e, bool) for e in v)):
                raise ConfigError(f"env.{key}={v!r}: a list of {self.state_dim} numbers (one "
                                  f"per state dimension; env.id={self.id})")
        if low is None or high is None:
            own_low, own_high = [], []
            for e in self.state_map:
                if "cos" in e:
                    own_low.append(-math.pi), own_high.append(math.pi)
                else:
                    own_low.append(float(obs.low[e["obs"]]))
                    own_high.append(float(obs.high[e["obs"]]))
            infinite = [j for j in range(self.state_dim)
                        if not (math.isfinite(own_low[j]) and math.isfinite(own_high[j]))]
            if infinite:
                raise ConfigError(
                    f"env.state_low and env.state_high are required for env.id={self.id}: its "
                    f"observation space is unbounded in state dimension(s) {infinite}, so the "
                    f"region the approximators cover must be given (docs/gym.md)")
            low, high = low or own_low, high or own_high
        self.state_low = [float(e) for e in low]
        self.state_high = [float(e) for e in high]

    def _dt(self, env, dt) -> float:
        """The environment's own step, unless ``dt`` gives it."""
        if dt is None:
            dt = getattr(env.unwrapped, "dt", None)
        if dt is None and env.metadata.get("render_fps"):
            dt = 1.0 / env.metadata["render_fps"]
        if dt is None:
            raise ConfigError(f"env.dt is required for env.id={self.id}: it names no step "
                              f"(env.unwrapped.dt, metadata render_fps)")
        if not isinstance(dt, (int, float)) or not (math.isfinite(dt) and dt > 0):
            raise ConfigError(f"env.dt={dt!r}: a finite number > 0, s")
        return float(dt)

    @property
    def labels(self) -> tuple[str, ...]:
        """The state dimensions' names for figures: the design model's ``labels`` where it has
        them, else from the observation's names through the state map (an angle of ``cos
        theta``, ``sin theta`` is ``theta [rad]``)."""
        own = getattr(self.design, "labels", None)
        if own is not None and len(own) == self.state_dim:
            return tuple(own)
        names = self.observation_names
        out = []
        for e in self.state_map:
            if "cos" not in e:
                out.append(names[e["obs"]])
                continue
            cos, sin = names[e["cos"]], names[e["sin"]]
            angle = cos[4:] if cos.startswith("cos ") and sin == f"sin {cos[4:]}" else \
                f"atan2({sin}, {cos})"
            out.append(f"{angle} [rad]")
        return tuple(out)

    @property
    def action_label(self) -> str:
        """The learner's action ``u`` in ``[-1, 1]`` in the environment's terms (figures):
        ``u (torque = 2 u N m)`` where the box is symmetric and the id's action is known, else
        the box it is scaled onto."""
        symmetric = np.allclose(self.act_low, -self.act_high) and np.allclose(
            self.act_high, self.act_high[0])
        known = ACTION_NAMES.get(self.id)
        if known is None or not symmetric:
            return f"u ([-1, 1] onto the action box {self.act_low.tolist()} to " \
                   f"{self.act_high.tolist()})"
        name, unit, per = known
        return f"u ({name} = {per * float(self.act_high[0]):g} u{' ' + unit if unit else ''})"

    @property
    def state_limits(self) -> tuple[tuple[float, float] | None, ...]:
        """Per state dimension, the environment's own limits where it has them (the DMC
        cart-pole's track, ``|x| <= 1.8`` m), else ``None``; drawn in the test-trial figure."""
        known = OBSERVATION_LIMITS.get(self.id, {})
        return tuple(known.get(e["obs"]) if "obs" in e else None for e in self.state_map)

    @property
    def replay(self) -> dict | None:
        """How the replay GIF draws this id (``REPLAYS``), its parts as state dimensions:
        ``{"kind": "pendulum", "angle": j}`` or ``{"kind": "cartpole", "position": i, "angle":
        j, "track": m, "pole": m}``; ``None`` where the id has no drawing or the state map lacks
        a part (the GIF then draws the states against time)."""
        known = REPLAYS.get(self.id)
        if known is None:
            return None
        entry = {"angle": "cos", "position": "obs"}       # how each part is mapped
        parts = {part: [j for j, e in enumerate(self.state_map)
                        if e.get(entry[part]) == known[part]]
                 for part in entry if part in known}
        if not all(parts.values()):
            return None
        drawing = {**known, **{part: dims[0] for part, dims in parts.items()}}
        if known["kind"] == "cartpole":                 # the track's end: the slider's limit
            drawing["track"] = OBSERVATION_LIMITS[self.id][known["position"]][1]
        return drawing

    @property
    def action_unit(self) -> str:
        """The unit of ``physical_action`` (``ACTION_NAMES``; none where the id's is unknown)."""
        known = ACTION_NAMES.get(self.id)
        return known[1] if known is not None else ""

    def physical_action(self, u: torch.Tensor) -> np.ndarray:
        """What the action ``u`` in ``[-1, 1]^m`` ``(P, m)`` moves, in ``action_unit``: the
        environment's action (``action``) times the actuator's gear (``ACTION_NAMES``)."""
        known = ACTION_NAMES.get(self.id)
        return self.action(u) * (known[2] if known is not None else 1.0)

    def state(self, obs: torch.Tensor) -> torch.Tensor:
        """``(..., obs_dim) -> (..., state_dim)``: the state map, angles wrapped."""
        cols = [torch.atan2(obs[..., e["sin"]], obs[..., e["cos"]]) if "cos" in e
                else obs[..., e["obs"]] for e in self.state_map]
        return torch.stack(cols, -1)

    def action(self, u: torch.Tensor) -> np.ndarray:
        """``u`` in ``[-1, 1]^m`` onto the action space's box ``(P, m)``, float64 for numpy."""
        u = u.detach().cpu().double().clamp(-1.0, 1.0).numpy()
        return self.act_low + 0.5 * (u + 1.0) * (self.act_high - self.act_low)

    def trials(self, population: int, generators: Sequence[torch.Generator],
               dtype: torch.dtype, device: torch.device | str = "cpu",
               fixed_start: bool = False) -> GymTrials:
        """``population`` copies, copy ``i`` reset first with learner ``i``'s seed
        (``generators[i].initial_seed()``: ``seed + i``), or all with ``TEST_SEED``."""
        seeds = ([TEST_SEED] * population if fixed_start
                 else [int(g.initial_seed()) for g in generators])
        return GymTrials(self, seeds, dtype, device)


class GymTrials:
    """``P`` copies of a Gymnasium environment as one ``SyncVectorEnv`` (same-step autoreset).
    Metrics: ``return`` (Gymnasium's, the goal), ``duration``, ``success``. All copies step
    every step (a vector environment cannot step a subset); an inactive learner's copy is driven
    with zero action and its state and results are ignored, so each learner's run is that of a
    single copy (the population contract). Its step runs on the host (numpy, the environment's
    own code): ``trainer.compile`` compiles the learner's part of the step and leaves this one
    eager (``host_clock`` with no kernels)."""

    host_clock = True

    def __init__(self, plant: GymPlant, seeds: Sequence[int], dtype: torch.dtype,
                 device: torch.device | str = "cpu") -> None:
        from gymnasium.vector import AutoresetMode, SyncVectorEnv
        self.plant, self.P = plant, len(seeds)
        self.dtype, self.device = dtype, torch.device(device)
        self.metrics = (plant.goal_name, "duration", "success")
        self.vec = SyncVectorEnv([lambda: make_env(plant.id, plant.max_episode_steps)
                                  for _ in seeds],
                                 autoreset_mode=AutoresetMode.SAME_STEP)
        obs, _ = self.vec.reset(seed=list(seeds))
        self.x = self._to_state(obs)
        self.steps = torch.zeros(self.P, dtype=torch.long, device=self.device)
        self.ret = torch.zeros(self.P, dtype=torch.float64, device=self.device)

    @property
    def dt(self) -> float:
        return self.plant.dt

    def _to_state(self, obs: np.ndarray) -> torch.Tensor:
        return self.plant.state(torch.as_tensor(obs, dtype=torch.float64)).to(
            self.dtype).to(self.device)

    def _unwrap(self, x_new: torch.Tensor, keep: torch.Tensor) -> torch.Tensor:
        """Angles continued from ``self.x`` where ``keep`` (the same trial), wrapped at starts."""
        out = x_new.clone()
        for j in (j for j, p in enumerate(self.plant.periodic) if p):
            cont = self.x[:, j] + wrap(x_new[:, j] - self.x[:, j])
            out[:, j] = torch.where(keep, cont, x_new[:, j])
        return out

    def step(self, u: torch.Tensor, active: torch.Tensor | None = None) -> Transition:
        """One step of every copy (module docstring); ended copies are already reset."""
        act = (torch.ones(self.P, dtype=torch.bool, device=self.device) if active is None
               else active)
        a = self.plant.action(torch.where(act[:, None], u, torch.zeros_like(u)))
        obs, r, term, trunc, _ = self.vec.step(a.astype(self.vec.single_action_space.dtype))
        as_mask = lambda v: torch.as_tensor(np.asarray(v), device=self.device) & act  # noqa: E731
        terminated, done = as_mask(term), as_mask(np.logical_or(term, trunc))
        r = torch.as_tensor(np.asarray(r, dtype=np.float64), device=self.device)
        self.ret = self.ret + torch.where(act, r, 0.0)
        self.steps = self.steps + act.long()
        reward = torch.where(terminated, r, r / self.plant.dt).to(self.dtype)
        record = {self.plant.goal_name: self.ret.to(self.dtype),
                  "duration": self.steps.to(self.dtype) * self.plant.dt,
                  "success": (self.ret >= self.plant.success_return).to(self.dtype)}
        x = self._unwrap(self._to_state(obs), act & ~done)
        self.x = torch.where(act[:, None], x, self.x)
        self.ret = torch.where(done, 0.0, self.ret)
        self.steps = torch.where(done, 0, self.steps)
        return Transition(reward, done, terminated, done, record)

    def kernels(self) -> list:
        """No tensor kernels to compile: the step is the environment's."""
        return []

    def state_dict(self) -> dict:
        """What can be saved (the copies' own states cannot; ``GymPlant.resumable``)."""
        return {"x": self.x, "steps": self.steps, "ret": self.ret}

    def load_state_dict(self, state: dict) -> None:
        raise ConfigError(f"resume: env.id={self.plant.id}: {self.plant.not_resumable}")

    def close(self) -> None:
        self.vec.close()
