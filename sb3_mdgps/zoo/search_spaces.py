"""Search spaces of the hyperparameter search (``train -optimize``), one per algorithm.

A search space draws a trial's hyperparameters with Optuna's ``trial.suggest_*`` and returns
them as a zoo config would write them (plain numbers, and ``policy_kwargs`` as an expression
string such as ``"dict(net_arch=[64, 64], activation_fn=nn.ReLU)"``), so a trial's
``config.yml`` and the study's best entry are ready zoo YAML.  The drawn values override the
config entry the study starts from (``default`` < env entry < ``--variant``); keys given with
``--hyperparams`` override the drawn ones (they are fixed for the study).

PPO and SAC follow rl-baselines3-zoo's samplers (``rl_zoo3/hyperparams_opt.py``): the same
parameters and ranges, under the same Optuna names (``one_minus_gamma``...), with these
changes:

- the paper's 3 x 64 network (``net_arch: paper``) is one more architecture choice, as the
  zoo_configs use it;
- PPO draws ``log_std_init`` in [-3, 0] (rl-zoo leaves it at SB3's 0, as zoo_configs/ppo.yml
  does: below it, and without an entropy bonus, PPO's exploration never rolled SUPERball
  forward in 292,500 steps; results/training/README.md), and caps
  ``batch_size`` at the rollout size (``n_steps`` x ``n_envs``);
- SAC draws ``learning_rate`` in [1e-5, 1e-2] instead of rl-zoo's [1e-5, 1]: the top two
  decades of a log-uniform range would take 40 % of the random start-up trials, at rates
  Adam rarely trains with.

``sac_cpu`` is rl-zoo's SAC space less its corner that is costly on a CPU: batch sizes up to
512 (not 1024 and 2048) and no 400 x 300 network.  With one gradient step per env step, a
60,000-step SuperBall-v0 trial on one core takes 6-137 min in rl-zoo's space (22 min on
average over its choices) and 6-26 min (10 on average) in this one
(``benchmarks/sac_step_cost.py``, ``benchmarks/results/sac_step_cost.json``).

MDGPS's ranges are centred on its SuperBall-v0 defaults and bounded by the runs of
docs/history.md (full observation, 292,500 steps, on the earlier robot model):

========================== ================= ===================================================
hyperparameter             range             why
========================== ================= ===================================================
``base_kl_step``           0.25-4, log       1 is the paper's; 2 peaked at 12.5 m and slid to
                                             6-11 m, 0.5 (with γ 0.9) gave the best in-training
                                             evaluation (14.8 m) on one seed of three
``n_samples``              5, 10, 15, 20, 25 15 is the paper's; 25 learnt slower (best 13.1 m)
                                             and collapsed late; the quick variant uses 5
``policy_train_steps``     1000-10000        5000 is the paper's; 10000 peaked at 11.2 m and
                                             fell to 3-5 m; the quick variant uses 1000
``learning_rate``          1e-4-3e-3, log    the S-step's Adam rate (1e-3, decayed to 0 over
                                             each S-step, minibatches of 25)
``dynamics_regularization`` 0.01-1, log      0.1 is SuperBall's; 3 stayed under 2.5 m after
                                             its start, 10 barely learnt (3.7 m); without a
                                             ridge the fitted dynamics grew 1.35x a step
``dynamics_prior_kwargs``  strength 0.1-10,  the GMM dynamics prior's pseudo-count (1: one
                           log               sample; not varied in the runs so far)
``policy_prior_strength``  0.005-0.5, log    0.05 is the default; 0.01 learnt as fast and slid
                                             back later, 1 blurred the linearisation and
                                             collapsed
``noise_smoothing``        0.5-4             the exploration noise's filter width in steps (2
                                             is the paper's; not varied in the runs so far)
========================== ================= ===================================================

MDGPS's samples per iteration follow from ``n_samples`` (conditions x samples x segment
steps), so at a fixed trial budget more samples mean fewer iterations.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from sb3_mdgps.zoo.config import ConfigError, RunConfig
from sb3_mdgps.zoo.literals import LiteralError, parse_literal

if TYPE_CHECKING:
    import optuna

#: Hidden layers of the architecture choices (rl-zoo's names, plus the paper's 3 x 64).
PPO_NET_ARCHS: dict[str, list[int]] = {
    "tiny": [64], "small": [64, 64], "medium": [256, 256], "paper": [64, 64, 64],
}
SAC_NET_ARCHS: dict[str, list[int]] = {
    "small": [64, 64], "medium": [256, 256], "big": [400, 300], "paper": [64, 64, 64],
}
#: rl-zoo's SAC batch sizes, and those of ``sac_cpu`` (at most 512).
SAC_BATCH_SIZES = (16, 32, 64, 128, 256, 512, 1024, 2048)
SAC_CPU_BATCH_SIZES = tuple(b for b in SAC_BATCH_SIZES if b <= 512)
#: ``sac_cpu``'s architectures: rl-zoo's without the 400 x 300 network.
SAC_CPU_NET_ARCHS = tuple(k for k in SAC_NET_ARCHS if k != "big")
ACTIVATIONS = {"tanh": "nn.Tanh", "relu": "nn.ReLU"}

Sampler = Callable[["optuna.Trial", RunConfig], dict[str, Any]]


@dataclass(frozen=True)
class SearchSpace:
    """A named search space: ``sample(trial, base)`` draws the hyperparameters of one trial
    of ``algo``; ``base`` is the parsed config entry the study starts from."""

    name: str
    algo: str
    sample: Sampler
    description: str


def _float_text(value: float) -> str:
    return repr(float(value))


def sample_ppo(trial: optuna.Trial, base: RunConfig) -> dict[str, Any]:
    """rl-zoo's PPO sampler (see the module's notes)."""
    batch_size = trial.suggest_categorical("batch_size", [32, 64, 128, 256, 512])
    n_steps = trial.suggest_categorical("n_steps", [32, 64, 128, 256, 512, 1024, 2048])
    one_minus_gamma = trial.suggest_float("one_minus_gamma", 1e-4, 0.03, log=True)
    one_minus_gae_lambda = trial.suggest_float("one_minus_gae_lambda", 1e-4, 0.1, log=True)
    learning_rate = trial.suggest_float("learning_rate", 1e-5, 2e-3, log=True)
    ent_coef = trial.suggest_float("ent_coef", 1e-8, 0.1, log=True)
    clip_range = trial.suggest_categorical("clip_range", [0.1, 0.2, 0.3, 0.4])
    n_epochs = trial.suggest_categorical("n_epochs", [1, 5, 10, 20])
    max_grad_norm = trial.suggest_float("max_grad_norm", 0.3, 2.0)
    net_arch = trial.suggest_categorical("net_arch", list(PPO_NET_ARCHS))
    activation_fn = trial.suggest_categorical("activation_fn", list(ACTIVATIONS))
    log_std_init = trial.suggest_float("log_std_init", -3.0, 0.0)
    layers = PPO_NET_ARCHS[net_arch]
    return {
        "n_steps": n_steps,
        "batch_size": min(batch_size, n_steps * base.n_envs),
        "gamma": 1.0 - one_minus_gamma,
        "gae_lambda": 1.0 - one_minus_gae_lambda,
        "learning_rate": learning_rate,
        "ent_coef": ent_coef,
        "clip_range": clip_range,
        "n_epochs": n_epochs,
        "max_grad_norm": max_grad_norm,
        "policy_kwargs": (
            f"dict(log_std_init={_float_text(log_std_init)}, "
            f"net_arch=dict(pi={layers}, vf={layers}), activation_fn={ACTIVATIONS[activation_fn]})"
        ),
    }


def _sample_sac(trial: optuna.Trial, batch_sizes: list[int],
                net_archs: list[str]) -> dict[str, Any]:
    """rl-zoo's SAC sampler over the given batch sizes and architectures."""
    gamma = trial.suggest_categorical("gamma", [0.9, 0.95, 0.98, 0.99, 0.995, 0.999, 0.9999])
    learning_rate = trial.suggest_float("learning_rate", 1e-5, 1e-2, log=True)
    batch_size = trial.suggest_categorical("batch_size", batch_sizes)
    buffer_size = trial.suggest_categorical("buffer_size", [10_000, 100_000, 1_000_000])
    learning_starts = trial.suggest_categorical("learning_starts", [0, 1000, 10_000, 20_000])
    train_freq = trial.suggest_categorical("train_freq", [1, 4, 8, 16, 32, 64, 128, 256, 512])
    tau = trial.suggest_categorical("tau", [0.001, 0.005, 0.01, 0.02, 0.05, 0.08])
    log_std_init = trial.suggest_float("log_std_init", -4.0, 1.0)
    net_arch = trial.suggest_categorical("net_arch", net_archs)
    return {
        "gamma": gamma,
        "learning_rate": learning_rate,
        "batch_size": batch_size,
        "buffer_size": buffer_size,
        "learning_starts": learning_starts,
        "train_freq": train_freq,
        "gradient_steps": train_freq,
        "tau": tau,
        "ent_coef": "auto",
        "policy_kwargs": (
            f"dict(log_std_init={_float_text(log_std_init)}, net_arch={SAC_NET_ARCHS[net_arch]})"
        ),
    }


def sample_sac(trial: optuna.Trial, base: RunConfig) -> dict[str, Any]:
    """rl-zoo's SAC sampler (see the module's notes)."""
    return _sample_sac(trial, list(SAC_BATCH_SIZES), list(SAC_NET_ARCHS))


def sample_sac_cpu(trial: optuna.Trial, base: RunConfig) -> dict[str, Any]:
    """rl-zoo's SAC sampler without its CPU-expensive corner (see the module's notes)."""
    return _sample_sac(trial, list(SAC_CPU_BATCH_SIZES), list(SAC_CPU_NET_ARCHS))


def _base_mapping(base: RunConfig, key: str) -> dict[str, Any]:
    """A mapping hyperparameter of the base entry (as written, or as its expression)."""
    value = base.raw.get(key)
    if isinstance(value, str):
        try:
            value = parse_literal(value)
        except LiteralError as exc:  # parse_config has accepted it already
            raise ConfigError(f"{key}: {exc}") from None
    return dict(value) if isinstance(value, dict) else {}


def sample_mdgps(trial: optuna.Trial, base: RunConfig) -> dict[str, Any]:
    """MDGPS's step size, samples, S-step, dynamics fit and priors, and exploration noise
    (ranges in the module's table)."""
    base_kl_step = trial.suggest_float("base_kl_step", 0.25, 4.0, log=True)
    n_samples = trial.suggest_categorical("n_samples", [5, 10, 15, 20, 25])
    policy_train_steps = trial.suggest_categorical("policy_train_steps", [1000, 2500, 5000, 10000])
    learning_rate = trial.suggest_float("learning_rate", 1e-4, 3e-3, log=True)
    ridge = trial.suggest_float("dynamics_regularization", 0.01, 1.0, log=True)
    prior = trial.suggest_float("dynamics_prior_strength", 0.1, 10.0, log=True)
    policy_prior = trial.suggest_float("policy_prior_strength", 0.005, 0.5, log=True)
    noise_smoothing = trial.suggest_float("noise_smoothing", 0.5, 4.0)
    return {
        "base_kl_step": base_kl_step,
        "n_samples": n_samples,
        "policy_train_steps": policy_train_steps,
        "learning_rate": learning_rate,
        "dynamics_regularization": ridge,
        # the entry's other prior options (projection_dim...) stay
        "dynamics_prior_kwargs": {**_base_mapping(base, "dynamics_prior_kwargs"),
                                  "strength": prior},
        "policy_prior_strength": policy_prior,
        "noise_smoothing": noise_smoothing,
    }


#: The search spaces by name (``--search-space``; default: the algorithm's own).
SEARCH_SPACES: dict[str, SearchSpace] = {
    "ppo": SearchSpace("ppo", "ppo", sample_ppo, "rl-zoo's PPO ranges"),
    "sac": SearchSpace("sac", "sac", sample_sac, "rl-zoo's SAC ranges"),
    "sac_cpu": SearchSpace("sac_cpu", "sac", sample_sac_cpu,
                           "rl-zoo's SAC ranges, batches <= 512, no 400 x 300 network"),
    "mdgps": SearchSpace("mdgps", "mdgps", sample_mdgps,
                         "MDGPS's step, samples, S-step, dynamics fit, priors and noise"),
}


def get_search_space(name: str | None, algo: str) -> SearchSpace:
    """The search space ``name`` (None: the one named after ``algo``), which must be one of
    ``algo``'s; a :class:`ConfigError` names the valid ones otherwise."""
    key = algo if name is None else name
    ours = sorted(k for k, s in SEARCH_SPACES.items() if s.algo == algo)
    if key not in SEARCH_SPACES:
        what = "no search space" if name is None else f"unknown search space {name!r}"
        raise ConfigError(f"{what} for {algo}; search spaces of {algo}: "
                          f"{', '.join(ours) or '(none)'}")
    space = SEARCH_SPACES[key]
    if space.algo != algo:
        raise ConfigError(f"search space {key!r} is for {space.algo}, not {algo}; search spaces "
                          f"of {algo}: {', '.join(ours) or '(none)'}")
    return space
