"""Run configurations: one YAML file says everything about a run, validated on load.

Schema (every key optional unless marked; defaults in ``DEFAULTS``)::

    env:                     # required
      id: Omni3GoToPose-v0   # required, a registered omni3_gym id
      kwargs: {}             # the environment's arguments
    algo: ppo                # required: ppo, sac, td3 (Stable-Baselines3) or tqc (sb3-contrib)
    policy: MlpPolicy
    algo_kwargs: {}          # keyword arguments of the SB3 algorithm, plain YAML
      # policy_kwargs.activation_fn is a name (tanh, relu, elu, leaky_relu, gelu, silu), not code
      # replay_buffer_class is a name (her, with an off-policy algorithm), with replay_buffer_kwargs beside it
      # action_noise (off-policy): {type: normal or ornstein_uhlenbeck, std: 0.1}, the same on every wheel
    n_envs: 16
    total_timesteps: 1000000
    normalize: {obs: true, reward: true, clip_obs: 10.0}   # or false
    eval: {freq: 20000, episodes: 50}                      # freq in environment steps
    checkpoint: {freq: 100000}                             # environment steps
    seed: 0

An unknown key, a wrong type or an unknown algorithm raises ``ConfigError`` naming
the key and the file.
"""

from __future__ import annotations

import copy
import difflib
import inspect
import math
import re
import types
import typing
from pathlib import Path
from typing import Any

import yaml


class ConfigError(ValueError):
    """A configuration that cannot be run; the message names the file and the key."""


class _Loader(yaml.SafeLoader):
    """YAML with the numbers of YAML 1.2: ``3e-4`` and ``1e6`` are floats (YAML 1.1 reads them as strings)."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
        |\.[0-9_]+(?:[eE][-+][0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)


def parse_yaml(text: str) -> Any:
    """YAML as the configs are read: safe, with YAML 1.2 numbers."""
    return yaml.load(text, Loader=_Loader)  # noqa: S506 - a SafeLoader subclass


ALGORITHMS = ("ppo", "sac", "td3", "tqc")
OFF_POLICY = ("sac", "td3", "tqc")  # a replay buffer: checkpointed beside the model, HER possible
ACTIVATIONS = ("tanh", "relu", "elu", "leaky_relu", "gelu", "silu")
REPLAY_BUFFERS = ("her",)
ACTION_NOISES = ("normal", "ornstein_uhlenbeck")

DEFAULTS: dict[str, Any] = {
    "env": {"id": None, "kwargs": {}},
    "algo": None,
    "policy": "MlpPolicy",
    "algo_kwargs": {},
    "n_envs": 16,
    "total_timesteps": 1_000_000,
    "normalize": {"obs": True, "reward": True, "clip_obs": 10.0},
    "eval": {"freq": 20_000, "episodes": 50},
    "checkpoint": {"freq": 100_000},
    "seed": 0,
}


class Interval(typing.NamedTuple):
    """The values an ``algo_kwargs`` number may take: from ``low`` to ``high`` (None: no bound on that side),
    each end included unless its ``open`` flag says otherwise."""

    low: float | None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False

    def holds(self, value: float) -> bool:
        above = self.low is None or (value > self.low if self.low_open else value >= self.low)
        below = self.high is None or (value < self.high if self.high_open else value <= self.high)
        return above and below

    def __str__(self) -> str:
        low = "-inf" if self.low is None else f"{self.low:g}"
        high = "inf" if self.high is None else f"{self.high:g}"
        opening = "(" if self.low_open or self.low is None else "["
        closing = ")" if self.high_open or self.high is None else "]"
        return f"in {opening}{low}, {high}{closing}"


_POSITIVE = Interval(0.0, low_open=True)
_AT_LEAST_ONE = Interval(1.0)
_NOT_NEGATIVE = Interval(0.0)
ALGO_KWARG_RANGES: dict[str, Interval] = {
    "learning_rate": _POSITIVE,  # a step size: zero learns nothing, below it ascends the loss
    "gamma": Interval(0.0, 1.0),  # a discount factor
    "gae_lambda": Interval(0.0, 1.0),  # the GAE's weighting of n-step returns
    "n_steps": _AT_LEAST_ONE,
    "batch_size": _AT_LEAST_ONE,
    "n_epochs": _AT_LEAST_ONE,
    "clip_range": _POSITIVE,
    "clip_range_vf": _POSITIVE,
    "ent_coef": _NOT_NEGATIVE,  # a number; SAC's "auto" is a string, not checked here
    "vf_coef": _NOT_NEGATIVE,
    "max_grad_norm": _POSITIVE,
    "target_kl": _POSITIVE,
    "buffer_size": _AT_LEAST_ONE,
    "learning_starts": _NOT_NEGATIVE,
    "tau": Interval(0.0, 1.0, low_open=True),  # the soft update's step: 0 never moves the target networks
    "train_freq": _AT_LEAST_ONE,
    "policy_delay": _AT_LEAST_ONE,
    "target_policy_noise": _NOT_NEGATIVE,
    "target_noise_clip": _NOT_NEGATIVE,
    "target_update_interval": _AT_LEAST_ONE,
    "top_quantiles_to_drop_per_net": _NOT_NEGATIVE,
}
"""The ranges of the SB3 algorithms' numeric arguments that they do not check themselves (or check only once
training has started, or by an assertion): a value outside is an error before any work. ``gradient_steps``
is -1 (as many as steps collected) or at least 1."""
ALGO_KWARG_RANGES_OF: dict[str, dict[str, Interval]] = {"ppo": {"batch_size": Interval(2.0)}}
"""Where an algorithm asks more than ``ALGO_KWARG_RANGES``: PPO normalises advantages over a minibatch, which
takes two samples (SB3 asserts it)."""

MAX_SEED = 2**32 - 1
"""The largest seed a run takes: SB3 seeds NumPy's global generator with it, which takes 32 bits."""

# key -> (type or types, nested schema or None); None types mean "any mapping passed through"
_SCHEMA: dict[str, Any] = {
    "env": (dict, {"id": (str, None), "kwargs": (dict, None)}),
    "algo": (str, None),
    "policy": (str, None),
    "algo_kwargs": (dict, None),
    "n_envs": (int, None),
    "total_timesteps": (int, None),
    "normalize": ((dict, bool), {"obs": (bool, None), "reward": (bool, None), "clip_obs": ((int, float), None)}),
    "eval": (dict, {"freq": (int, None), "episodes": (int, None)}),
    "checkpoint": (dict, {"freq": (int, None)}),
    "seed": (int, None),
}


_TYPE_NAMES = {dict: "a mapping", bool: "a boolean", int: "an integer", float: "a number", str: "a string"}


def _type_name(types: Any) -> str:
    types = types if isinstance(types, tuple) else (types,)
    return " or ".join(_TYPE_NAMES.get(t, t.__name__) for t in types)


def _check(node: Any, schema: dict[str, Any], where: str, source: str) -> None:
    if not isinstance(node, dict):
        raise ConfigError(f"{source}: {where or 'the config'} must be a mapping, got {type(node).__name__}")
    for key, value in node.items():
        path = f"{where}.{key}" if where else str(key)
        if key not in schema:
            raise ConfigError(f"{source}: unknown key '{path}'; known keys here: {sorted(schema)}")
        types, nested = schema[key]
        types_t = types if isinstance(types, tuple) else (types,)
        if int in types_t and isinstance(value, float) and value.is_integer():
            node[key] = value = int(value)  # 1e6 steps: scientific notation for a whole number
        ok = isinstance(value, types_t) and not (isinstance(value, bool) and bool not in types_t)
        if not ok:
            raise ConfigError(f"{source}: '{path}' must be {_type_name(types)}, got {value!r}")
        if nested is not None and isinstance(value, dict):
            _check(value, nested, path, source)


def _merge(base: dict[str, Any], update: dict[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(base)
    for key, value in update.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict) and key not in ("algo_kwargs",):
            out[key] = _merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def validate(raw: dict[str, Any], source: str = "<config>") -> dict[str, Any]:
    """Check ``raw`` against the schema and return it completed with the defaults."""
    _check(raw, _SCHEMA, "", source)
    config = _merge(DEFAULTS, raw)
    if config["normalize"] is True:
        config["normalize"] = dict(DEFAULTS["normalize"])
    if isinstance(config["normalize"], dict):
        clip = config["normalize"].get("clip_obs", DEFAULTS["normalize"]["clip_obs"])
        if not (math.isfinite(clip) and clip > 0):  # VecNormalize clips to [-clip, clip]: 0 zeroes every observation
            raise ConfigError(f"{source}: 'normalize.clip_obs' must be a finite number > 0, got {clip!r}")
    if not config["env"]["id"]:
        raise ConfigError(f"{source}: 'env.id' is required")
    if config["algo"] not in ALGORITHMS:
        raise ConfigError(f"{source}: 'algo' must be one of {list(ALGORITHMS)}, got {config['algo']!r}")
    for key in ("n_envs", "total_timesteps", "eval.freq", "eval.episodes", "checkpoint.freq"):
        node: Any = config
        for part in key.split("."):
            node = node[part]
        if node < 1:
            raise ConfigError(f"{source}: '{key}' must be >= 1, got {node!r}")
    if not 0 <= config["seed"] <= MAX_SEED:
        raise ConfigError(f"{source}: 'seed' must be in [0, 2**32 - 1] (NumPy's global seed), got {config['seed']!r}")
    import omni3_gym

    if config["env"]["id"] not in omni3_gym.ENV_IDS:
        raise ConfigError(f"{source}: 'env.id' must be one of {list(omni3_gym.ENV_IDS)}, got {config['env']['id']!r}")
    kwargs = config["algo_kwargs"]
    policy_kwargs = kwargs.get("policy_kwargs", {})
    if not isinstance(policy_kwargs, dict):
        raise ConfigError(f"{source}: 'algo_kwargs.policy_kwargs' must be a mapping")
    activation = policy_kwargs.get("activation_fn")
    if activation is not None and activation not in ACTIVATIONS:
        raise ConfigError(
            f"{source}: 'algo_kwargs.policy_kwargs.activation_fn' must be one of {list(ACTIVATIONS)}, "
            f"got {activation!r}"
        )
    buffer = kwargs.get("replay_buffer_class")
    if buffer is not None and (config["algo"] not in OFF_POLICY or buffer not in REPLAY_BUFFERS):
        raise ConfigError(
            f"{source}: 'algo_kwargs.replay_buffer_class' must be one of {list(REPLAY_BUFFERS)}, "
            f"with an off-policy algorithm ({', '.join(OFF_POLICY)})"
        )
    noise = kwargs.get("action_noise")
    if noise is not None:
        where = f"{source}: 'algo_kwargs.action_noise'"
        if config["algo"] not in OFF_POLICY:
            raise ConfigError(f"{where} is for the off-policy algorithms ({', '.join(OFF_POLICY)})")
        if not isinstance(noise, dict) or set(noise) != {"type", "std"}:
            raise ConfigError(f"{where} must be a mapping {{type: normal, std: 0.1}}, got {noise!r}")
        if noise["type"] not in ACTION_NOISES:
            raise ConfigError(f"{where}.type must be one of {list(ACTION_NOISES)}, got {noise['type']!r}")
        std = noise["std"]
        if isinstance(std, bool) or not isinstance(std, (int, float)) or not (math.isfinite(std) and std > 0):
            raise ConfigError(f"{where}.std must be a positive number, got {std!r}")
    return config


def algorithm_class(name: str) -> Any:
    """The SB3 (or sb3-contrib, for TQC) class of an algorithm name of ``ALGORITHMS``."""
    if name == "tqc":
        try:
            from sb3_contrib import TQC
        except ImportError as error:
            raise ConfigError("algo 'tqc' needs sb3-contrib: pip install sb3-contrib (in the 'train' extra)") from error
        return TQC
    import stable_baselines3

    if name not in ALGORITHMS:
        raise ConfigError(f"'algo' must be one of {list(ALGORITHMS)}, got {name!r}")
    return getattr(stable_baselines3, name.upper())


def bundled_configs() -> Path:
    """The folder of the configs the package ships (``configs/`` of the repository, ``omni3_gym.configs`` in an
    installed package)."""
    from importlib import resources

    return Path(str(resources.files("omni3_gym.configs")))


def bundled_names() -> list[str]:
    """The names of the run configs the package ships (``ppo_go_to_pose``...), which ``resolve`` takes."""
    return sorted(p.stem for p in bundled_configs().glob("*.yaml") if not p.stem.endswith(".sweep"))


def resolve(config: str | Path) -> Path:
    """A config's file: ``config`` itself where it is a file's path (a YAML suffix or a folder in it), else the
    bundled config of that name (``omni3-train ppo_go_to_pose``); a ``ConfigError`` lists the names otherwise."""
    path = Path(config)
    if path.exists() or path.suffix in (".yaml", ".yml") or len(path.parts) > 1:
        return path
    bundled = bundled_configs() / f"{path.name}.yaml"
    if bundled.is_file():
        return bundled
    raise ConfigError(f"{config}: no such config file, and no bundled config of that name; bundled: {bundled_names()}")


def load(path: str | Path, overrides: list[str] | None = None) -> dict[str, Any]:
    """Load, apply ``key.path=value`` overrides (values parsed as YAML) and validate a config file (a path, or a
    bundled config's name: ``resolve``)."""
    path = resolve(path)
    source = str(path)
    try:
        raw = parse_yaml(path.read_text())
    except FileNotFoundError as error:
        raise ConfigError(f"{source}: no such config file") from error
    except UnicodeDecodeError as error:
        raise ConfigError(
            f"{source}: not a YAML config (not UTF-8 text: {error.reason} at byte {error.start})"
        ) from None
    except IsADirectoryError:
        raise ConfigError(f"{source}: a folder, not a config file") from None
    except yaml.YAMLError as error:
        raise ConfigError(f"{source}: not valid YAML: {error}") from error
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise ConfigError(f"{source}: the config must be a mapping of keys to values, got a {type(raw).__name__}")
    for item in overrides or []:
        if "=" not in item:
            raise ConfigError(f"--set {item!r}: expected key.path=value")
        key, value = item.split("=", 1)
        set_path(raw, key, parse_yaml(value), f"--set {item!r}")
    return validate(raw, source)


def set_path(raw: dict[str, Any], key: str, value: Any, where: str) -> None:
    """Put ``value`` at the dotted key path ``key`` of the raw config ``raw``, creating the mappings on the
    way; ``ConfigError`` (prefixed with ``where``) when a part of the path holds something else."""
    node = raw
    parts = key.split(".")
    for part in parts[:-1]:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise ConfigError(f"{where}: '{part}' is not a mapping")
    node[parts[-1]] = value


def sb3_kwargs(config: dict[str, Any], n_actions: int = 3) -> dict[str, Any]:
    """The algorithm's keyword arguments with the names of the schema resolved to objects; ``n_actions``
    sizes the action noise (3 wheels, or 3 body-velocity components, in every omni3_gym env)."""
    kwargs = copy.deepcopy(config["algo_kwargs"])
    noise = kwargs.get("action_noise")
    if noise is not None:
        import numpy as np
        from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

        noise_class = NormalActionNoise if noise["type"] == "normal" else OrnsteinUhlenbeckActionNoise
        kwargs["action_noise"] = noise_class(mean=np.zeros(n_actions), sigma=np.full(n_actions, float(noise["std"])))
    policy_kwargs = kwargs.get("policy_kwargs")
    if policy_kwargs and "activation_fn" in policy_kwargs:
        import torch.nn as nn

        table = {
            "tanh": nn.Tanh,
            "relu": nn.ReLU,
            "elu": nn.ELU,
            "leaky_relu": nn.LeakyReLU,
            "gelu": nn.GELU,
            "silu": nn.SiLU,
        }
        policy_kwargs["activation_fn"] = table[policy_kwargs["activation_fn"]]
    if isinstance(kwargs.get("train_freq"), list):  # YAML has no tuples; SB3 takes (2, "episode") as a tuple only
        kwargs["train_freq"] = tuple(kwargs["train_freq"])
    if kwargs.get("replay_buffer_class") == "her":
        from stable_baselines3 import HerReplayBuffer

        kwargs["replay_buffer_class"] = HerReplayBuffer
    return kwargs


def dump(config: dict[str, Any], path: Path) -> None:
    path.write_text(yaml.safe_dump(config, sort_keys=False))


def _accepts(annotation: Any, value: Any) -> bool | None:
    """Whether ``value`` fits a simple annotation (int, float, bool, str, mappings, sequences, their
    unions and Optional); None where the annotation says nothing checkable."""
    if annotation is inspect.Parameter.empty or annotation is Any:
        return None
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        verdicts = [_accepts(a, value) for a in typing.get_args(annotation)]
        if any(v is True for v in verdicts):
            return True
        return None if any(v is None for v in verdicts) else False
    if annotation is type(None):
        return value is None
    if annotation is bool:
        return isinstance(value, bool)
    if annotation is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if annotation is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if annotation is str:
        return isinstance(value, str)
    if annotation is dict or origin is dict:
        return isinstance(value, dict)
    if origin in (list, tuple) or annotation in (list, tuple):
        return isinstance(value, (list, tuple))
    return None


def _describe(annotation: Any) -> str:
    args = typing.get_args(annotation) if typing.get_origin(annotation) in (typing.Union, types.UnionType) else ()
    names = [_TYPE_NAMES[a] for a in (args or (annotation,)) if a in _TYPE_NAMES]
    if type(None) in args:
        names.append("null")
    return " or ".join(names) or str(annotation)


def check_runnable(config: dict[str, Any], source: str = "<config>") -> None:
    """What ``validate`` cannot see without the libraries: ``policy`` among the algorithm's policy
    names, every ``algo_kwargs`` key in its constructor's signature with a value of its annotated
    type, and ``env.kwargs`` accepted by the environment, which is built once and closed. Raises
    ``ConfigError`` naming the file and the key path."""
    import gymnasium as gym

    algo_class = algorithm_class(config["algo"])
    policies = sorted(algo_class.policy_aliases)
    if config["policy"] not in policies:
        raise ConfigError(
            f"{source}: 'policy' must be one of {policies} for {config['algo']}, got {config['policy']!r}"
        )
    signature = inspect.signature(algo_class.__init__)
    try:
        hints = typing.get_type_hints(algo_class.__init__)
    except Exception:  # an annotation that does not resolve: check by the defaults' types only
        hints = {}
    reserved = {"self", "policy", "env", "seed", "device", "tensorboard_log", "verbose", "_init_setup_model"}
    known = sorted(set(signature.parameters) - reserved)
    for key, value in config["algo_kwargs"].items():
        path = f"algo_kwargs.{key}"
        if key in reserved:
            raise ConfigError(f"{source}: '{path}' is set by the training script; remove it")
        if key not in signature.parameters:
            close = difflib.get_close_matches(key, known, n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise ConfigError(f"{source}: unknown key '{path}' for {config['algo']}{hint} (known: {known})")
        annotation = hints.get(key, signature.parameters[key].annotation)
        if key in ("policy_kwargs", "replay_buffer_class", "replay_buffer_kwargs", "action_noise"):
            continue  # names of the schema, checked by validate and resolved by sb3_kwargs
        if (
            isinstance(value, float)
            and value.is_integer()
            and _accepts(annotation, int(value))
            and not _accepts(annotation, value)
        ):
            config["algo_kwargs"][key] = value = int(value)  # n_steps: 2e3
        if _accepts(annotation, value) is False:
            raise ConfigError(f"{source}: '{path}' must be {_describe(annotation)}, got {value!r}")
        if isinstance(value, float) and not math.isfinite(value):
            raise ConfigError(f"{source}: '{path}' must be finite, got {value!r}")
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            interval = ALGO_KWARG_RANGES_OF.get(config["algo"], {}).get(key, ALGO_KWARG_RANGES.get(key))
            if interval is not None and not interval.holds(value):
                raise ConfigError(f"{source}: '{path}' must be {interval}, got {value!r}")
            if key == "gradient_steps" and value != -1 and value < 1:
                raise ConfigError(f"{source}: '{path}' must be -1 (one per step collected) or >= 1, got {value!r}")
    _check_policy_kwargs(config, algo_class, source)
    train_freq = config["algo_kwargs"].get("train_freq")
    if isinstance(train_freq, list):
        if not (
            len(train_freq) == 2
            and isinstance(train_freq[0], int)
            and not isinstance(train_freq[0], bool)
            and train_freq[0] >= 1
            and train_freq[1] in ("step", "episode")
        ):
            raise ConfigError(
                f"{source}: 'algo_kwargs.train_freq' must be a number of steps, or [n, step] or [n, episode] with "
                f"n >= 1, got {train_freq!r}"
            )
        if train_freq[1] == "episode" and config["n_envs"] != 1:
            raise ConfigError(  # SB3 asserts it once the first rollout starts
                f"{source}: 'algo_kwargs.train_freq' {train_freq!r} counts episodes, which SB3 takes with one env "
                f"only: set n_envs to 1 (it is {config['n_envs']}), or count steps"
            )
    ent_coef = config["algo_kwargs"].get("ent_coef")
    if isinstance(ent_coef, str) and not re.fullmatch(r"auto(_[0-9]*\.?[0-9]+(e-?[0-9]+)?)?", ent_coef):
        raise ConfigError(
            f"{source}: 'algo_kwargs.ent_coef' must be a number, 'auto' or 'auto_<start>', got {ent_coef!r}"
        )
    target_entropy = config["algo_kwargs"].get("target_entropy")
    if isinstance(target_entropy, str) and target_entropy != "auto":
        raise ConfigError(f"{source}: 'algo_kwargs.target_entropy' must be a number or 'auto', got {target_entropy!r}")
    try:
        env = gym.make(config["env"]["id"], **config["env"]["kwargs"])
    except (TypeError, ValueError) as error:
        cause = error.__cause__ or error  # gym.make re-raises a TypeError with its own suffix
        raise ConfigError(f"{source}: 'env.kwargs' are not accepted by {config['env']['id']}: {cause}") from None
    own_limit = getattr(env.unwrapped, "max_episode_steps", None)  # the env's time limit, in steps
    limits = [k for k in (own_limit, config["env"]["kwargs"].get("max_episode_steps")) if k]
    env.close()
    if config["algo_kwargs"].get("replay_buffer_class") == "her":
        _check_her_start(config, min(limits) if limits else None, signature, source)


def _check_policy_kwargs(config: dict[str, Any], algo_class: Any, source: str) -> None:
    """``algo_kwargs.policy_kwargs`` keys against the policy class's constructor (SB3 raises a TypeError as it
    builds the model otherwise), and TQC's ``top_quantiles_to_drop_per_net`` below its ``n_quantiles`` (beyond
    it, the target's slice of quantiles counts from the end and TQC trains on a wrong target without a word)."""
    policy_kwargs = config["algo_kwargs"].get("policy_kwargs", {})
    policy_class = algo_class.policy_aliases[config["policy"]]
    parameters = inspect.signature(policy_class.__init__).parameters
    given_by_sb3 = {"self", "observation_space", "action_space", "lr_schedule"}
    known = sorted(set(parameters) - given_by_sb3)
    for key in policy_kwargs:
        if key not in parameters or key in given_by_sb3:
            close = difflib.get_close_matches(str(key), known, n=1)
            hint = f"; did you mean '{close[0]}'?" if close else ""
            raise ConfigError(
                f"{source}: unknown key 'algo_kwargs.policy_kwargs.{key}' for {config['algo']}'s "
                f"{config['policy']}{hint} (known: {known})"
            )
    if config["algo"] == "tqc":
        algo_defaults = inspect.signature(algo_class.__init__).parameters
        drop = config["algo_kwargs"].get(
            "top_quantiles_to_drop_per_net", algo_defaults["top_quantiles_to_drop_per_net"].default
        )
        quantiles = policy_kwargs.get("n_quantiles", parameters["n_quantiles"].default)
        if isinstance(drop, int) and isinstance(quantiles, int) and drop >= quantiles:
            raise ConfigError(
                f"{source}: 'algo_kwargs.top_quantiles_to_drop_per_net' must be below n_quantiles ({quantiles}), "
                f"got {drop}"
            )


def _check_her_start(config: dict[str, Any], episode_steps: int | None, signature: Any, source: str) -> None:
    """HER samples from finished episodes only (SB3 raises a RuntimeError mid-run otherwise). The goal envs
    never terminate, so the ``n_envs`` sub-envs finish their first episodes together, at total step
    ``episode_steps * n_envs``, and SB3 first samples at the first total step beyond ``learning_starts``:
    ``learning_starts >= (episode_steps - 1) * n_envs`` (measured both sides of it in this package's run)."""
    path = "algo_kwargs.learning_starts"
    starts = config["algo_kwargs"].get("learning_starts", signature.parameters["learning_starts"].default)
    if config["total_timesteps"] <= starts:
        return  # no sample is ever drawn
    if episode_steps is None:
        raise ConfigError(
            f"{source}: HER ('algo_kwargs.replay_buffer_class: her') samples finished episodes, and "
            f"{config['env']['id']}'s never end here (time_limit is infinite): give a time_limit in env.kwargs"
        )
    least = (episode_steps - 1) * config["n_envs"]
    if starts < least:
        raise ConfigError(
            f"{source}: '{path}' must be at least (episode steps - 1) x n_envs = ({episode_steps} - 1) x "
            f"{config['n_envs']} = {least} with HER, whose first sample needs a finished episode; got {starts}"
        )
