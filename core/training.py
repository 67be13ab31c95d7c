"""Training baselines with stable-baselines3 on the cye envs (``cye train``).

One call trains PPO, A2C or DQN on a flat action wrapper of a registered env, in vectorised
worker processes (`SubprocVecEnv`, one per core by default), with a progress bar, SB3 zip
checkpoints, TensorBoard event files (when the ``tensorboard`` package is installed; a CSV of
the same scalars always), per-episode Monitor CSVs (the learning curves), and a ``run.json``
describing the run. It resumes from any of its checkpoints.

Wrappers (``--wrapper``):
- ``discrete``: `DiscretePrimitives` — the ready-made primitive menu (Goto / AreaCoverage per
  1 m cell, Move, Turn, Vacuum, Stop, GoHome, Continue).
- ``box``: `BoxPrimitives` — 8 primitive scores and every parameter in [-1, 1].
- ``lowlevel``: `LowLevelPrimitives` — only the four fixed Moves and two Turns of the discrete
  menu, the vacuum switched on at reset: what an agent has *without* the primitives.
By default each wrapper sits on the semi-MDP `RunToCompletion`, so one agent step runs a
primitive to its end (``--no-semi-mdp``: one agent step = one 0.2 s decision period).

Every input is checked before a worker starts or a weight moves: the algorithm, the env id,
the wrapper against the algorithm's action spaces (DQN needs Discrete), and a checkpoint to
resume from (present, a readable SB3 zip, the same algorithm, the same spaces).

Checkpoints are SB3 zips. SB3 stores some entries of a zip pickled; `load_checkpoint` passes
`custom_objects` for every one of them, so none is unpickled, and torch reads the weights with
``weights_only=True``. Even so, load checkpoints only from sources you trust.
"""

from __future__ import annotations

import json
import math
import os
import platform
import re
import sys
import time
import zipfile
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from cye.envs.wrappers import BoxPrimitives, DiscretePrimitives, RunToCompletion
from cye.types import Move, Turn, Vacuum

if TYPE_CHECKING:
    from stable_baselines3.common.base_class import BaseAlgorithm
    from stable_baselines3.common.vec_env import VecEnv

ALGORITHMS = ("ppo", "a2c", "dqn")
WRAPPERS = ("discrete", "box", "lowlevel")
#: The action-space types each algorithm accepts (SB3's own support table).
ALGO_ACTION_SPACES: dict[str, tuple[type[spaces.Space], ...]] = {
    "ppo": (spaces.Discrete, spaces.Box, spaces.MultiDiscrete, spaces.MultiBinary),
    "a2c": (spaces.Discrete, spaces.Box, spaces.MultiDiscrete, spaces.MultiBinary),
    "dqn": (spaces.Discrete,),
}
#: The action space each wrapper gives (known without building an env).
WRAPPER_ACTION_SPACES: dict[str, type[spaces.Space]] = {
    "discrete": spaces.Discrete,
    "box": spaces.Box,
    "lowlevel": spaces.Discrete,
}
#: Hyper-parameters used unless overridden (``--hp key=value``). PPO's are sized for the
#: semi-MDP: an episode is a few dozen decisions, a rollout of 2 x 128 holds ~8 episodes.
DEFAULT_HYPERPARAMS: dict[str, dict[str, Any]] = {
    "ppo": {
        "n_steps": 128,
        "batch_size": 64,
        "n_epochs": 10,
        "learning_rate": 3e-4,
        "gamma": 0.99,
        "gae_lambda": 0.95,
        "ent_coef": 0.01,
        "clip_range": 0.2,
    },
    "a2c": {"n_steps": 16, "learning_rate": 7e-4, "gamma": 0.99, "ent_coef": 0.01},
    "dqn": {
        "buffer_size": 50_000,
        "learning_starts": 500,
        "batch_size": 64,
        "train_freq": 4,
        "target_update_interval": 500,
        "exploration_fraction": 0.3,
        "exploration_final_eps": 0.05,
        "learning_rate": 1e-4,
        "gamma": 0.99,
    },
}
#: The episode statistics every Monitor CSV carries besides return, length and wall time.
EPISODE_KEYS = ("coverage", "collisions", "sim_time")


class TrainingError(ValueError):
    """A bad input to training (algorithm, env id, wrapper, checkpoint), raised before it starts."""


# ---------------------------------------------------------------------------- env building
class LowLevelPrimitives(DiscretePrimitives):
    """Discrete(6): only the fixed Moves (ahead, back, left, right) and Turns (left, right) of
    `DiscretePrimitives`; the vacuum is switched on at reset (one 0.2 s step), so the agent has
    nothing to decide but how to drive. What the primitives buy is this menu's shortfall."""

    def __init__(self, env: gym.Env, **kwargs: Any) -> None:
        super().__init__(env, area_cells=False, **kwargs)
        self.primitives = tuple(p for p in self.primitives if isinstance(p, Move | Turn))
        self.action_space = spaces.Discrete(len(self.primitives))

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        """Reset, then switch the vacuum on (the step's reward is dropped; it cleans nothing)."""
        self.env.reset(**kwargs)
        obs, _, _, _, info = self.env.step(Vacuum(on=True))
        return obs, info


def make_env(
    env_id: str = "cye/Vacuum-v0",
    wrapper: str = "discrete",
    semi_mdp: bool = True,
    coverage_map: bool = True,
    env_kwargs: Mapping[str, Any] | None = None,
    monitor_file: str | None = None,
    max_duration: float = 120.0,
    inner: Callable[[gym.Env], gym.Env] | None = None,
) -> gym.Env:
    """The env an agent trains on: ``gym.make(env_id)`` [-> `inner`, e.g. a recorder]
    [-> `RunToCompletion`] -> wrapper [-> SB3 `Monitor` writing `monitor_file`, with coverage,
    collisions and sim time]."""
    import cye  # noqa: F401  (registers the envs, also in a fresh worker process)

    if wrapper not in WRAPPERS:
        raise TrainingError(f"unknown wrapper {wrapper!r}; choose one of {', '.join(WRAPPERS)}")
    kwargs = dict(env_kwargs or {})
    if coverage_map:
        kwargs.setdefault("include_coverage_map", True)
    env: gym.Env = gym.make(env_id, **kwargs)
    if inner is not None:
        env = inner(env)
    if semi_mdp:
        env = RunToCompletion(env, max_duration=max_duration)
    env = {"discrete": DiscretePrimitives, "box": BoxPrimitives, "lowlevel": LowLevelPrimitives}[
        wrapper
    ](env)
    if monitor_file is not None:
        from stable_baselines3.common.monitor import Monitor

        env = Monitor(env, monitor_file, info_keywords=EPISODE_KEYS)
    return env


# ---------------------------------------------------------------------------- checkpoints
@dataclass(frozen=True)
class CheckpointInfo:
    """What a checkpoint zip says about itself, read without unpickling anything."""

    path: Path
    algo: str
    num_timesteps: int
    action_space: dict[str, Any]
    observation_space: dict[str, Any]
    serialized_keys: tuple[str, ...]
    data: dict[str, Any] = field(repr=False)


def _algo_of(data: Mapping[str, Any]) -> str:
    module = str(data.get("policy_class", {}).get("__module__", ""))
    if "dqn" in module or "exploration_schedule" in data:
        return "dqn"
    if "clip_range" in data or "n_epochs" in data:
        return "ppo"
    if "policies" in module and "gae_lambda" in data:
        return "a2c"
    raise TrainingError(f"cannot tell which algorithm wrote the checkpoint (policy {module!r})")


def inspect_checkpoint(path: str | os.PathLike[str]) -> CheckpointInfo:
    """Open an SB3 zip and read its JSON header; raise `TrainingError` if it is missing,
    not a zip, or lacks the entries SB3 writes (data, policy weights)."""
    p = Path(path)
    if not p.is_file():
        raise TrainingError(f"checkpoint {p} does not exist")
    if not zipfile.is_zipfile(p):
        raise TrainingError(f"checkpoint {p} is not an SB3 zip (corrupt or another format)")
    try:
        with zipfile.ZipFile(p) as archive:
            names = set(archive.namelist())
            missing = {"data", "policy.pth"} - names
            if missing:
                raise TrainingError(f"checkpoint {p} lacks {sorted(missing)}: not an SB3 zip")
            bad = archive.testzip()
            if bad is not None:
                raise TrainingError(f"checkpoint {p} is corrupt (bad CRC in {bad})")
            data = json.loads(archive.read("data").decode("utf-8"))
    except (zipfile.BadZipFile, UnicodeDecodeError, json.JSONDecodeError, OSError) as err:
        raise TrainingError(f"checkpoint {p} is corrupt: {err}") from None
    if not isinstance(data, dict) or "action_space" not in data:
        raise TrainingError(f"checkpoint {p} has no action space in its data: not an SB3 zip")
    serialized = tuple(k for k, v in data.items() if isinstance(v, dict) and ":serialized:" in v)
    return CheckpointInfo(
        path=p,
        algo=_algo_of(data),
        num_timesteps=int(data.get("num_timesteps", 0)),
        action_space=dict(data.get("action_space", {})),
        observation_space=dict(data.get("observation_space", {})),
        serialized_keys=serialized,
        data=data,
    )


def _space_mismatch(info: CheckpointInfo, env: gym.Env) -> str | None:
    """Why the checkpoint's spaces differ from the env's, from their readable JSON fields."""
    act, obs = info.action_space, info.observation_space
    want = env.action_space
    if type(want).__name__ not in str(act.get(":type:", "")):
        return f"its action space is {act.get(':type:')}, the env's is {want}"
    if isinstance(want, spaces.Discrete) and str(act.get("n")) != str(int(want.n)):
        return f"its action space is Discrete({act.get('n')}), the env's is {want}"
    if isinstance(want, spaces.Box) and list(act.get("_shape", [])) != list(want.shape):
        return f"its action space has shape {act.get('_shape')}, the env's {want.shape}"
    if isinstance(env.observation_space, spaces.Dict) and "spaces" in obs:
        have = str(dict(env.observation_space.spaces))
        if str(obs["spaces"]) != have:
            return f"its observations are {obs['spaces']}, the env's are {have}"
    return None


def _custom_objects(info: CheckpointInfo, env: gym.Env | VecEnv) -> dict[str, Any]:
    """Replacements for every pickled entry of the zip, rebuilt from the algorithm and env."""
    from stable_baselines3 import A2C, DQN, PPO

    cls = {"ppo": PPO, "a2c": A2C, "dqn": DQN}[info.algo]
    replacements: dict[str, Any] = {
        "policy_class": cls.policy_aliases["MultiInputPolicy"]
        if isinstance(env.observation_space, spaces.Dict)
        else cls.policy_aliases["MlpPolicy"],
        "observation_space": env.observation_space,
        "action_space": env.action_space,
        # rebuilt by _setup_model from the plain entries (learning_rate, exploration_*)
        "lr_schedule": None,
        "exploration_schedule": None,
        "rollout_buffer_class": None,
        "replay_buffer_class": None,
        # the last rollout's state and episode statistics: rebuilt when training resumes
        "_last_obs": None,
        "_last_original_obs": None,
        "_last_episode_starts": None,
        "ep_info_buffer": None,
        "ep_success_buffer": None,
    }
    if "clip_range" in info.serialized_keys:
        text = str(info.data["clip_range"].get("value_schedule", ""))
        match = re.search(r"val=([0-9.eE+-]+)", text)
        replacements["clip_range"] = float(match.group(1)) if match else 0.2
    if "policy_kwargs" in info.serialized_keys:
        replacements["policy_kwargs"] = _rebuild_policy_kwargs(info)
    if "train_freq" in info.serialized_keys:  # not readable in the zip: from the run's run.json
        replacements["train_freq"] = _run_hyperparams(info.path).get(
            "train_freq", DEFAULT_HYPERPARAMS["dqn"]["train_freq"]
        )
    unknown = set(info.serialized_keys) - set(replacements)
    if unknown:
        raise TrainingError(
            f"checkpoint {info.path} has pickled entries {sorted(unknown)} that cye does not "
            "rebuild; refusing to unpickle them"
        )
    return {k: v for k, v in replacements.items() if k in info.serialized_keys}


def _run_hyperparams(zip_path: Path) -> dict[str, Any]:
    """The hyper-parameters in the run.json beside a model (or one folder up, for checkpoints)."""
    for folder in (zip_path.parent, zip_path.parent.parent):
        try:
            return dict(json.loads((folder / "run.json").read_text())["hyperparams"])
        except (OSError, json.JSONDecodeError, KeyError, TypeError, ValueError):
            continue
    return {}


def _safe_classes() -> dict[str, Any]:
    """Classes a pickled ``policy_kwargs`` may name, by the text SB3 stores beside the pickle."""
    import torch
    from stable_baselines3.common import torch_layers

    classes = [
        torch.optim.Adam,
        torch.optim.AdamW,
        torch.optim.RMSprop,
        torch.optim.SGD,
        torch.nn.Tanh,
        torch.nn.ReLU,
        torch.nn.ELU,
        torch.nn.LeakyReLU,
        torch.nn.SiLU,
        torch.nn.GELU,
        torch_layers.CombinedExtractor,
        torch_layers.FlattenExtractor,
        torch_layers.NatureCNN,
    ]
    return {f"<class '{c.__module__}.{c.__qualname__}'>": c for c in classes}


def _rebuild_policy_kwargs(info: CheckpointInfo) -> dict[str, Any]:
    """``policy_kwargs`` from its readable JSON fields (A2C's RMSprop optimiser, net_arch, ...);
    a class outside `_safe_classes` is refused rather than unpickled."""
    readable = {k: v for k, v in info.data["policy_kwargs"].items() if not k.startswith(":")}
    safe = _safe_classes()
    out: dict[str, Any] = {}
    for key, value in readable.items():
        if isinstance(value, str) and value.startswith("<"):
            if value not in safe:
                raise TrainingError(
                    f"checkpoint {info.path}: policy_kwargs[{key!r}] = {value} is not a class "
                    "cye rebuilds; refusing to unpickle it"
                )
            out[key] = safe[value]
        else:
            out[key] = value
    return out


def load_checkpoint(
    path: str | os.PathLike[str],
    env: gym.Env | VecEnv | None = None,
    algo: str | None = None,
    device: str = "cpu",
    spaces_of: gym.Env | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> BaseAlgorithm:
    """Load an SB3 zip without unpickling: checks it (`inspect_checkpoint`), that it was written
    by `algo` (if given) and matches the spaces of `spaces_of` (default `env`), then lets SB3
    load it with `custom_objects` for every pickled entry; `overrides` replace saved
    hyper-parameters (e.g. learning_rate). Raises `TrainingError`."""
    info = inspect_checkpoint(path)
    if algo is not None and info.algo != algo:
        raise TrainingError(
            f"checkpoint {info.path} was written by {info.algo.upper()}, not {algo.upper()}"
        )
    reference = spaces_of if spaces_of is not None else env
    if reference is None:
        raise TrainingError("load_checkpoint needs an env (or spaces_of) to check the spaces")
    why = _space_mismatch(info, reference)  # type: ignore[arg-type]
    if why:
        raise TrainingError(f"checkpoint {info.path} does not fit this env: {why}")
    from stable_baselines3 import A2C, DQN, PPO

    cls = {"ppo": PPO, "a2c": A2C, "dqn": DQN}[info.algo]
    try:
        return cls.load(
            info.path,
            env=env,
            device=device,
            custom_objects=_custom_objects(info, reference),
            **dict(overrides or {}),
        )
    except TrainingError:
        raise
    except (RuntimeError, KeyError, ValueError, zipfile.BadZipFile, EOFError) as err:
        raise TrainingError(f"checkpoint {info.path} cannot be loaded: {err}") from None


# ---------------------------------------------------------------------------- configuration
@dataclass
class TrainConfig:
    """One training run. `timesteps` is the run's total budget in agent steps (with the semi-MDP:
    primitives run to completion); resuming trains what a checkpoint still lacks of it."""

    algo: str = "ppo"
    env_id: str = "cye/Vacuum-v0"
    timesteps: int = 20_000
    seed: int = 0
    wrapper: str = "discrete"
    n_envs: int = 2
    out: str = "runs/ppo"
    resume: str | None = None
    semi_mdp: bool = True
    coverage_map: bool = True
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    hyperparams: dict[str, Any] = field(default_factory=dict)
    checkpoint_every: int = 2_000
    max_minutes: float | None = None
    progress: bool = True
    tensorboard: bool = True
    torch_threads: int = 1


def check_config(cfg: TrainConfig) -> CheckpointInfo | None:
    """Every check that can fail, before anything trains; raises `TrainingError` naming the
    bad input. Returns the checkpoint's header when resuming."""
    import cye  # noqa: F401

    if cfg.algo not in ALGORITHMS:
        raise TrainingError(
            f"unknown algorithm {cfg.algo!r}; choose one of {', '.join(ALGORITHMS)}"
        )
    if cfg.env_id not in gym.registry:
        known = ", ".join(sorted(k for k in gym.registry if k.startswith("cye/")))
        raise TrainingError(f"unknown env id {cfg.env_id!r}; the cye envs are {known}")
    if cfg.wrapper not in WRAPPERS:
        raise TrainingError(f"unknown wrapper {cfg.wrapper!r}; choose one of {', '.join(WRAPPERS)}")
    space = WRAPPER_ACTION_SPACES[cfg.wrapper]
    accepted = ALGO_ACTION_SPACES[cfg.algo]
    if not issubclass(space, accepted):
        names = " or ".join(s.__name__ for s in accepted)
        raise TrainingError(
            f"{cfg.algo.upper()} needs a {names} action space; --wrapper {cfg.wrapper} gives "
            f"{space.__name__} (use --wrapper discrete or lowlevel)"
        )
    if cfg.timesteps < 1:
        raise TrainingError(f"--timesteps must be >= 1, got {cfg.timesteps}")
    if cfg.n_envs < 1:
        raise TrainingError(f"--n-envs must be >= 1, got {cfg.n_envs}")
    if cfg.checkpoint_every < 1:
        raise TrainingError(f"--checkpoint-every must be >= 1, got {cfg.checkpoint_every}")
    if cfg.max_minutes is not None and not cfg.max_minutes > 0:
        raise TrainingError(f"--max-minutes must be > 0, got {cfg.max_minutes}")
    unknown = set(cfg.hyperparams) - _known_hyperparams(cfg.algo)
    if unknown:
        raise TrainingError(f"{cfg.algo.upper()} has no hyper-parameter(s) {sorted(unknown)}")
    info = None
    if cfg.resume is not None:
        info = inspect_checkpoint(cfg.resume)
        if info.algo != cfg.algo:
            raise TrainingError(
                f"checkpoint {info.path} was written by {info.algo.upper()}; "
                f"--algo {cfg.algo} cannot resume it"
            )
    # one env in this process: its real spaces (and the env kwargs) are checked too
    try:
        probe = make_env(cfg.env_id, cfg.wrapper, cfg.semi_mdp, cfg.coverage_map, cfg.env_kwargs)
    except TrainingError:
        raise
    except (TypeError, ValueError) as err:
        raise TrainingError(f"cannot build {cfg.env_id} with {cfg.env_kwargs}: {err}") from None
    try:
        if not isinstance(probe.action_space, accepted):
            raise TrainingError(
                f"{cfg.algo.upper()} cannot act in {probe.action_space} (--wrapper {cfg.wrapper})"
            )
        if info is not None:
            why = _space_mismatch(info, probe)
            if why:
                raise TrainingError(f"checkpoint {info.path} does not fit this env: {why}")
            _custom_objects(info, probe)  # refuses pickled entries it would have to unpickle
    finally:
        probe.close()
    return info


def _known_hyperparams(algo: str) -> set[str]:
    import inspect

    from stable_baselines3 import A2C, DQN, PPO

    cls = {"ppo": PPO, "a2c": A2C, "dqn": DQN}[algo]
    return set(inspect.signature(cls.__init__).parameters) - {
        "self",
        "policy",
        "env",
        "seed",
        "device",
        "tensorboard_log",
        "verbose",
        "_init_setup_model",
    }


def parse_hyperparams(items: list[str] | None, option: str = "--hp") -> dict[str, Any]:
    """``["n_steps=256", "ent_coef=0.02", "policy_kwargs={\\"net_arch\\": [64, 64]}"]`` -> dict;
    values are JSON (numbers, strings in quotes, lists, dicts) or else plain strings."""
    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise TrainingError(f"{option} takes key=value, got {item!r}")
        try:
            out[key.strip()] = json.loads(value)
        except json.JSONDecodeError:
            out[key.strip()] = value
    return out


# ---------------------------------------------------------------------------- callbacks
def _callbacks(cfg: TrainConfig, out: Path, target: int) -> list[Any]:
    from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback

    class EpisodeStats(BaseCallback):
        """Logs the mean coverage, collisions and sim time of recent episodes (TensorBoard)."""

        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            buffer = self.model.ep_info_buffer or []
            for key in EPISODE_KEYS:
                values = [ep[key] for ep in buffer if key in ep]
                if values:
                    self.logger.record(f"rollout/ep_{key}_mean", float(np.mean(values)))

    class Progress(BaseCallback):
        """A tqdm bar over the run's agent steps, with recent episodes' coverage."""

        def _on_training_start(self) -> None:
            from tqdm import tqdm

            self.bar = tqdm(
                total=target,
                initial=self.model.num_timesteps,
                unit="step",
                desc=f"{cfg.algo} {cfg.wrapper}",
                disable=not cfg.progress,
                dynamic_ncols=True,
            )

        def _on_step(self) -> bool:
            self.bar.update(self.model.num_timesteps - self.bar.n)
            buffer = self.model.ep_info_buffer
            if buffer and self.n_calls % 20 == 0:
                cov = np.mean([ep.get("coverage", 0.0) for ep in buffer])
                self.bar.set_postfix(episodes=len(buffer), coverage=f"{cov:.3f}", refresh=False)
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

    class WallClock(BaseCallback):
        """Stops training once `max_minutes` of wall time have passed."""

        def __init__(self, seconds: float) -> None:
            super().__init__()
            self.seconds = seconds
            self.stopped = False

        def _on_training_start(self) -> None:
            self.start = time.perf_counter()

        def _on_step(self) -> bool:
            if time.perf_counter() - self.start > self.seconds:
                self.stopped = True
                return False
            return True

    callbacks: list[Any] = [
        CheckpointCallback(
            save_freq=max(cfg.checkpoint_every // cfg.n_envs, 1),
            save_path=str(out / "checkpoints"),
            name_prefix=cfg.algo,
        ),
        EpisodeStats(),
        Progress(),
    ]
    if cfg.max_minutes is not None:
        callbacks.append(WallClock(60.0 * cfg.max_minutes))
    return callbacks


def tensorboard_available() -> bool:
    """Whether SB3 can write TensorBoard event files (it needs the ``tensorboard`` package)."""
    try:
        import tensorboard  # noqa: F401
        from torch.utils.tensorboard import SummaryWriter  # noqa: F401
    except ImportError:
        return False
    return True


# ---------------------------------------------------------------------------- training
@dataclass(frozen=True)
class TrainResult:
    """What a run left behind."""

    out: Path
    model_path: Path
    timesteps: int
    wall_s: float
    episodes: int
    stopped_by_clock: bool


def _vec_env(cfg: TrainConfig, out: Path) -> VecEnv:
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    (out / "monitor").mkdir(parents=True, exist_ok=True)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    fns: list[Callable[[], gym.Env]] = [
        partial(
            make_env,
            cfg.env_id,
            cfg.wrapper,
            cfg.semi_mdp,
            cfg.coverage_map,
            cfg.env_kwargs,
            str(out / "monitor" / f"{stamp}-env{i}"),
        )
        for i in range(cfg.n_envs)
    ]
    venv = SubprocVecEnv(fns) if cfg.n_envs > 1 else DummyVecEnv(fns)
    venv.seed(cfg.seed)
    return venv


def train(cfg: TrainConfig) -> TrainResult:
    """Run `cfg` (see the module doc); every bad input raises `TrainingError` first."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    info = check_config(cfg)
    import torch
    from stable_baselines3 import A2C, DQN, PPO
    from stable_baselines3.common.logger import configure

    torch.set_num_threads(max(1, cfg.torch_threads))
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    cls = {"ppo": PPO, "a2c": A2C, "dqn": DQN}[cfg.algo]
    venv = _vec_env(cfg, out)
    try:
        if info is not None:
            probe = make_env(
                cfg.env_id, cfg.wrapper, cfg.semi_mdp, cfg.coverage_map, cfg.env_kwargs
            )
            try:
                model = load_checkpoint(
                    info.path, venv, cfg.algo, spaces_of=probe, overrides=cfg.hyperparams
                )
            finally:
                probe.close()
            model.set_random_seed(cfg.seed + model.num_timesteps)
        else:
            params = {**DEFAULT_HYPERPARAMS[cfg.algo], **cfg.hyperparams}
            model = cls("MultiInputPolicy", venv, seed=cfg.seed, device="cpu", verbose=0, **params)
        formats = ["csv"] + (["tensorboard"] if cfg.tensorboard and tensorboard_available() else [])
        if cfg.tensorboard and "tensorboard" not in formats:
            print(
                "cye train: the tensorboard package is not installed; logging CSV only "
                "(pip install tensorboard for TensorBoard event files)",
                file=sys.stderr,
            )
        model.set_logger(configure(str(out / "logs"), formats))
        start_steps = model.num_timesteps
        remaining = cfg.timesteps - start_steps
        callbacks = _callbacks(cfg, out, cfg.timesteps)
        _write_run_json(cfg, out, start_steps, status="running")
        t0 = time.perf_counter()
        if remaining > 0:
            model.learn(
                total_timesteps=remaining,
                callback=callbacks,
                reset_num_timesteps=False,
                progress_bar=False,
            )
        wall = time.perf_counter() - t0
        model_path = out / "model.zip"
        model.save(model_path)
        stopped = any(getattr(c, "stopped", False) for c in callbacks)
        episodes = len(read_monitor(out))
        _write_run_json(
            cfg,
            out,
            start_steps,
            status="done",
            timesteps=model.num_timesteps,
            wall_s=wall,
            episodes=episodes,
            stopped_by_clock=stopped,
        )
        return TrainResult(out, model_path, model.num_timesteps, wall, episodes, stopped)
    finally:
        venv.close()


def _write_run_json(cfg: TrainConfig, out: Path, start: int, **extra: Any) -> None:
    import stable_baselines3

    record = {
        "config": asdict(cfg),
        "hyperparams": {**DEFAULT_HYPERPARAMS[cfg.algo], **cfg.hyperparams},
        "resumed_at": start if cfg.resume else None,
        "machine": machine_line(),
        "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
        "versions": {"stable_baselines3": stable_baselines3.__version__, "python": sys.version},
        **extra,
    }
    path = out / "run.json"
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(record, indent=2, default=str))
    tmp.replace(path)


def machine_line() -> str:
    """One line naming this machine: CPU, cores, OS, Python."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (
        f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, "
        f"Python {platform.python_version()}"
    )


def read_monitor(run_dir: str | os.PathLike[str]) -> list[dict[str, float]]:
    """Every finished training episode of a run (all its Monitor CSVs), in wall-time order:
    dicts with r (return), l (agent steps), t (s since its worker started), wall (epoch s),
    coverage, collisions, sim_time."""
    rows: list[dict[str, float]] = []
    for csv_path in sorted(Path(run_dir, "monitor").glob("*.monitor.csv")):
        lines = csv_path.read_text().splitlines()
        if len(lines) < 2:
            continue
        try:
            t_start = float(json.loads(lines[0].lstrip("#")).get("t_start", 0.0))
        except (json.JSONDecodeError, AttributeError, TypeError, ValueError):
            t_start = 0.0
        header = lines[1].split(",")
        for line in lines[2:]:
            values = line.split(",")
            if len(values) != len(header):
                continue
            try:
                row = {k: float(v) for k, v in zip(header, values, strict=True)}
            except ValueError:
                continue
            row["wall"] = t_start + row.get("t", 0.0)
            rows.append(row)
    rows.sort(key=lambda r: r["wall"])
    return rows


def learning_curve(run_dir: str | os.PathLike[str], window: int = 20) -> dict[str, np.ndarray]:
    """Training episodes' coverage (and its running mean over `window`) against cumulative agent
    steps and wall minutes. With several workers the steps are summed in finishing order."""
    rows = read_monitor(run_dir)
    if not rows:
        return {k: np.zeros(0) for k in ("steps", "minutes", "coverage", "smooth", "ret")}
    steps = np.cumsum([r["l"] for r in rows])
    cov = np.array([r.get("coverage", math.nan) for r in rows])
    k = max(1, min(window, len(cov)))
    smooth = np.convolve(cov, np.ones(k) / k, mode="full")[: len(cov)]
    smooth[: k - 1] = np.cumsum(cov[: k - 1]) / np.arange(1, k) if k > 1 else smooth[: k - 1]
    return {
        "steps": steps.astype(float),
        "minutes": (np.array([r["wall"] for r in rows]) - rows[0]["wall"] + rows[0]["t"]) / 60.0,
        "coverage": cov,
        "smooth": smooth,
        "ret": np.array([r["r"] for r in rows]),
    }
