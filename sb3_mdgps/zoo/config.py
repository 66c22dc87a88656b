"""Hyperparameter files in rl-baselines3-zoo's format, validated in full before any use.

A file ``zoo_configs/<algo>.yml`` maps entry names to hyperparameters::

    default:            # merged under every entry of this file
      policy: MlpPolicy
    SuperBall-v0:       # the entry of an env id
      n_timesteps: !!float 3e5
      policy_kwargs: "dict(net_arch=[64, 64, 64], activation_fn=nn.ReLU)"
      env_kwargs: {observation_mode: full}
    SuperBall-v0/limited:   # a variant, chosen with --variant limited
      env_kwargs: {observation_mode: limited}

Entries merge ``default`` < ``<env id>`` < ``<env id>/<variant>`` < command-line overrides
(``env_kwargs`` merge key by key, everything else is replaced).  Keys the runner reads itself
are :data:`ZOO_KEYS`; every other key must be a constructor argument of the algorithm.
String values of :data:`EXPRESSION_KEYS` are parsed by :mod:`sb3_mdgps.zoo.literals`, never
evaluated; ``"lin_<x>"`` for :data:`SCHEDULE_KEYS` is a linear schedule from x to 0.
"""

from __future__ import annotations

import copy
import importlib
import inspect
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import yaml
from stable_baselines3.common.utils import LinearSchedule
from stable_baselines3.common.vec_env import VecNormalize

from sb3_mdgps.run_folder.agent import MAKE_KWARGS
from sb3_mdgps.run_folder.literals import LiteralError, parse_literal
from sb3_mdgps.zoo.algos import AlgoInfo, get_algo

#: Keys the runner interprets (rl-baselines3-zoo's names); the rest go to the algorithm.
ZOO_KEYS = frozenset(
    {"n_timesteps", "policy", "policy_kwargs", "n_envs", "normalize", "env_kwargs", "env_wrapper"}
)
#: Keys whose string values are literal expressions (``"dict(...)"``, ``"(1, 'step')"``).
EXPRESSION_KEYS = frozenset(
    {
        "policy_kwargs",
        "env_kwargs",
        "normalize",
        "train_freq",
        "replay_buffer_kwargs",
        "dynamics_prior_kwargs",
    }
)
#: Keys that accept ``"lin_<x>"`` (linear decay from x to 0 over training).
SCHEDULE_KEYS = frozenset({"learning_rate", "clip_range", "clip_range_vf"})
#: Module prefixes an ``env_wrapper`` may be imported from.
WRAPPER_MODULES = ("gymnasium.wrappers", "stable_baselines3.common", "envs", "sb3_mdgps")
#: Name of the entry merged under every other entry.
DEFAULT_ENTRY = "default"


class ConfigError(ValueError):
    """A hyperparameter file, entry or command-line option is invalid."""


def check_integer(name: str, value: Any, low: int = 1, *, unit: str = "",
                  error: type[ValueError] = ConfigError) -> None:
    """Raise ``error`` naming ``name`` unless ``value`` is an int (not a bool) >= ``low``."""
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise error(f"{name} must be an integer >= {low}{unit}, got {value!r}")


def default_config_dir() -> Path:
    """``./zoo_configs`` if it exists, else the ``zoo_configs`` of the source checkout."""
    here = Path.cwd() / "zoo_configs"
    return here if here.is_dir() else Path(__file__).resolve().parents[2] / "zoo_configs"


def load_file(path: str | Path) -> dict[str, dict[str, Any]]:
    """Read a hyperparameter file: a mapping of entry names to mappings."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"hyperparameter file {path} does not exist")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path} is not valid YAML: {exc}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path} must map entry names to hyperparameters, got {type(data)}")
    for name, entry in data.items():
        if not isinstance(entry, dict):
            raise ConfigError(f"{path}: entry {name!r} must be a mapping, got {entry!r}")
    return data


def merge_entries(*entries: Mapping[str, Any]) -> dict[str, Any]:
    """Later entries override earlier ones; ``env_kwargs`` merge key by key."""
    out: dict[str, Any] = {}
    for entry in entries:
        for key, value in entry.items():
            if key == "env_kwargs" and isinstance(out.get(key), dict) and isinstance(value, dict):
                out[key] = {**out[key], **value}
            else:
                out[key] = copy.deepcopy(value)
    return out


def select_entry(
    data: Mapping[str, Mapping[str, Any]], env_id: str, variant: str | None, source: str
) -> dict[str, Any]:
    """Merge ``default``, the env's entry and the variant's entry of a loaded file."""
    key = env_id if variant is None else f"{env_id}/{variant}"
    if variant is not None and key not in data:
        raise ConfigError(
            f"{source} has no entry {key!r} for variant {variant!r}; entries: {', '.join(data)}"
        )
    if key not in data and DEFAULT_ENTRY not in data:
        raise ConfigError(
            f"{source} has no entry for {env_id!r} and no {DEFAULT_ENTRY!r} entry; "
            f"entries: {', '.join(data) or '(none)'}"
        )
    parts = [data.get(DEFAULT_ENTRY, {}), data.get(env_id, {})]
    if variant is not None:
        parts.append(data[key])
    return merge_entries(*parts)


@dataclass(frozen=True)
class RunConfig:
    """A validated, parsed configuration of one training run.

    ``raw`` is the merged entry as written in YAML (saved as the run's ``config.yml`` and
    parsed again on ``--resume``); the other fields are its parsed form.
    """

    algo: str
    env_id: str
    raw: dict[str, Any]
    n_timesteps: int
    policy: str
    n_envs: int
    env_kwargs: dict[str, Any]
    make_kwargs: dict[str, Any]
    normalize: dict[str, Any] | None
    env_wrappers: tuple[tuple[type, dict[str, Any]], ...]
    algo_kwargs: dict[str, Any] = field(default_factory=dict)

    @property
    def info(self) -> AlgoInfo:
        return get_algo(self.algo)


def _expression(key: str, value: Any, where: str) -> Any:
    if not isinstance(value, str):
        return value
    try:
        return parse_literal(value)
    except LiteralError as exc:
        raise ConfigError(f"{where}: {key}: {exc}") from None


def _count(key: str, value: Any, where: str, low: int = 1) -> int:
    """An integer count, accepting YAML floats such as ``1e6`` that are whole numbers."""
    if isinstance(value, float) and math.isfinite(value) and value.is_integer():
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ConfigError(f"{where}: {key} must be an integer >= {low}, got {value!r}")
    return value


def _mapping(key: str, value: Any, where: str) -> dict[str, Any]:
    value = _expression(key, value, where)
    if value is None:
        return {}
    if not isinstance(value, dict) or not all(isinstance(k, str) for k in value):
        raise ConfigError(f"{where}: {key} must be a mapping with string keys, got {value!r}")
    return dict(value)


def _schedule(key: str, value: Any, where: str) -> Any:
    if isinstance(value, str):
        if not value.startswith("lin_"):
            raise ConfigError(f"{where}: {key} must be a number or 'lin_<number>', got {value!r}")
        try:
            start = float(value[4:])
        except ValueError:
            raise ConfigError(f"{where}: {key}: bad linear schedule {value!r}") from None
        if not (math.isfinite(start) and start > 0):
            raise ConfigError(f"{where}: {key}: a linear schedule must start at a finite "
                              f"number > 0, got {value!r}")
        return LinearSchedule(start, 0.0, 1.0)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where}: {key} must be a number or 'lin_<number>', got {value!r}")
    return value


def _normalize(value: Any, info: AlgoInfo, algo: str, where: str) -> dict[str, Any] | None:
    value = _expression("normalize", value, where)
    if value is None or value is False:
        return None
    if value is True:
        value = {}
    if not isinstance(value, dict):
        raise ConfigError(f"{where}: normalize must be a bool or a mapping, got {value!r}")
    if not info.normalize:
        raise ConfigError(f"{where}: normalize is not supported by {algo}")
    allowed = set(inspect.signature(VecNormalize.__init__).parameters) - {"self", "venv"}
    unknown = sorted(set(value) - allowed)
    if unknown:
        raise ConfigError(
            f"{where}: unknown normalize options {unknown}; valid: {', '.join(sorted(allowed))}"
        )
    return dict(value)


def _import_wrapper(path: Any, where: str) -> type:
    if not isinstance(path, str) or "." not in path:
        raise ConfigError(f"{where}: env_wrapper must be 'module.Class', got {path!r}")
    module_name, _, cls_name = path.rpartition(".")
    if not any(module_name == m or module_name.startswith(m + ".") for m in WRAPPER_MODULES):
        raise ConfigError(
            f"{where}: env_wrapper {path!r} is outside the allowed modules "
            f"{', '.join(WRAPPER_MODULES)}"
        )
    try:
        cls = getattr(importlib.import_module(module_name), cls_name)
    except (ImportError, AttributeError):
        raise ConfigError(f"{where}: env_wrapper {path!r} cannot be imported") from None
    if not (isinstance(cls, type) and issubclass(cls, gym.Wrapper)):
        raise ConfigError(f"{where}: env_wrapper {path!r} is not a gymnasium.Wrapper class")
    return cls


def _wrappers(value: Any, where: str) -> tuple[tuple[type, dict[str, Any]], ...]:
    """zoo's forms: ``"mod.Class"``, ``{"mod.Class": {kwargs}}`` or a list of these."""
    if value is None:
        return ()
    items = value if isinstance(value, list) else [value]
    out = []
    for item in items:
        if isinstance(item, str):
            out.append((_import_wrapper(item, where), {}))
        elif isinstance(item, dict) and len(item) == 1:
            (path, kwargs), = item.items()
            out.append((_import_wrapper(path, where), _mapping("env_wrapper", kwargs, where)))
        else:
            raise ConfigError(
                f"{where}: env_wrapper items must be 'module.Class' or "
                f"{{'module.Class': {{kwargs}}}}, got {item!r}"
            )
    return tuple(out)


def parse_config(algo: str, env_id: str, raw: Mapping[str, Any], source: str) -> RunConfig:
    """Validate and parse a merged entry; every problem is a :class:`ConfigError`."""
    where = f"{source} [{algo} on {env_id}]"
    try:
        info = get_algo(algo)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    raw = dict(raw)
    allowed = ZOO_KEYS | info.hyperparameters
    unknown = sorted(set(raw) - allowed)
    if unknown:
        runner_set = sorted(set(unknown) & {"seed", "verbose", "device", "tensorboard_log", "env"})
        hint = f" ({', '.join(runner_set)}: set by the runner's options)" if runner_set else ""
        raise ConfigError(
            f"{where}: unknown hyperparameters {unknown}{hint}; valid keys: "
            + ", ".join(sorted(allowed))
        )
    if "n_timesteps" not in raw:
        raise ConfigError(f"{where}: n_timesteps is missing (or pass -n)")
    n_timesteps = _count("n_timesteps", raw["n_timesteps"], where)
    policy = raw.get("policy", "MlpPolicy")
    aliases = getattr(info.cls, "policy_aliases", {})
    if policy not in aliases:
        raise ConfigError(
            f"{where}: unknown policy {policy!r}; valid policies: {', '.join(sorted(aliases))}"
        )
    n_envs = _count("n_envs", raw.get("n_envs", 1), where)
    if n_envs > 1 and not info.multi_env:
        raise ConfigError(f"{where}: {algo} trains on one env, got n_envs={n_envs}")
    all_env_kwargs = _mapping("env_kwargs", raw.get("env_kwargs"), where)
    make_kwargs = {k: v for k, v in all_env_kwargs.items() if k in MAKE_KWARGS}
    env_kwargs = {k: v for k, v in all_env_kwargs.items() if k not in MAKE_KWARGS}
    normalize = _normalize(raw.get("normalize", False), info, algo, where)
    wrappers = _wrappers(raw.get("env_wrapper"), where)

    _check_values(info, raw, where)
    algo_kwargs: dict[str, Any] = {}
    for key, value in raw.items():
        if key in ZOO_KEYS:
            continue
        if key in SCHEDULE_KEYS:
            value = _schedule(key, value, where)
        elif key in EXPRESSION_KEYS:
            value = _expression(key, value, where)
        algo_kwargs[key] = value
    if "policy_kwargs" in raw:
        algo_kwargs["policy_kwargs"] = _mapping("policy_kwargs", raw["policy_kwargs"], where)
    return RunConfig(
        algo=algo,
        env_id=env_id,
        raw=raw,
        n_timesteps=n_timesteps,
        policy=policy,
        n_envs=n_envs,
        env_kwargs=env_kwargs,
        make_kwargs=make_kwargs,
        normalize=normalize,
        env_wrappers=wrappers,
        algo_kwargs=algo_kwargs,
    )


def _check_values(info: AlgoInfo, raw: Mapping[str, Any], where: str) -> None:
    """The algorithm's :attr:`~sb3_mdgps.zoo.algos.AlgoInfo.checks` of the values given
    (a schedule ``"lin_<x>"`` on x)."""
    for key, check in info.checks.items():
        if key not in raw:
            continue
        value = raw[key]
        if key in SCHEDULE_KEYS and isinstance(value, str):
            continue  # _schedule checks "lin_<x>" and names any other string
        problem = check(value)
        if problem is not None:
            raise ConfigError(f"{where}: {key} must be {problem}, got {raw[key]!r}")


def is_plain(value: Any) -> bool:
    """Whether ``value`` is YAML-safe data (so it can be saved in ``config.yml`` as is)."""
    if value is None or isinstance(value, (bool, int, float, str)):
        return True
    if isinstance(value, (list, tuple)):
        return all(is_plain(v) for v in value)
    if isinstance(value, dict):
        return all(isinstance(k, str) and is_plain(v) for k, v in value.items())
    return False


def build_config(
    algo: str,
    env_id: str,
    conf_file: str | Path | None = None,
    variant: str | None = None,
    hyperparams: Mapping[str, Any] | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
    n_timesteps: int | None = None,
) -> RunConfig:
    """Load ``conf_file`` (default ``zoo_configs/<algo>.yml``), select and merge the entry,
    apply command-line overrides, and validate the result."""
    try:
        get_algo(algo)
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    path = Path(conf_file) if conf_file is not None else default_config_dir() / f"{algo}.yml"
    entry = select_entry(load_file(path), env_id, variant, str(path))
    overrides: dict[str, Any] = dict(hyperparams or {})
    if env_kwargs:
        overrides["env_kwargs"] = dict(env_kwargs)
    if n_timesteps is not None:
        overrides["n_timesteps"] = n_timesteps
    for key, value in overrides.items():
        if not is_plain(value):
            raise ConfigError(f"override {key}={value!r} must be plain data (write it as a string)")
    return parse_config(algo, env_id, merge_entries(entry, overrides), str(path))
