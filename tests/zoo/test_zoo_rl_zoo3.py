"""The zoo_configs in rl-baselines3-zoo itself: its ``train`` on SuperBall-v0 with PPO, and with
MDGPS through the launcher that registers it (a few hundred env steps each)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ROOT / "zoo_configs"


@pytest.mark.parametrize("algo", ["ppo", "sac", "mdgps"])
def test_every_env_entry_is_complete_for_rl_zoo3(algo):
    """rl_zoo3 reads an env's entry alone (no ``default`` merge): each names its policy."""
    data = yaml.safe_load((CONFIGS / f"{algo}.yml").read_text())
    envs = [k for k in data if k != "default" and "/" not in k]
    assert envs
    for env in envs:
        assert data[env].get("policy") == "MlpPolicy", env
        assert "n_timesteps" in data[env], env


def test_launcher_registers_mdgps():
    pytest.importorskip("rl_zoo3")
    from rl_zoo3.utils import ALGOS

    from sb3_mdgps.mdgps import MDGPS
    from sb3_mdgps.zoo.rl_zoo3_train import register_mdgps

    register_mdgps()
    assert ALGOS["mdgps"] is MDGPS and "ppo" in ALGOS


def _run(args: list[str], tmp_path: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH",
                                                                                  "")])}
    done = subprocess.run([sys.executable, "-m", *args, "-f", str(tmp_path / "logs"),
                           "--eval-freq", "-1", "--seed", "0"],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return done


@pytest.mark.slow
def test_rl_zoo3_trains_ppo_from_zoo_configs(tmp_path):
    """About 30 s: rl_zoo3's train with zoo_configs/ppo.yml (4 envs, VecNormalize), rollouts
    cut to 32 steps."""
    pytest.importorskip("rl_zoo3")
    from stable_baselines3 import PPO

    _run(["rl_zoo3.train", "--algo", "ppo", "--env", "SuperBall-v0", "--gym-packages",
          "sb3_mdgps", "--conf-file", "zoo_configs/ppo.yml", "-n", "256", "-params",
          "n_steps:32", "batch_size:32", "n_epochs:1"], tmp_path)
    run = tmp_path / "logs" / "ppo" / "SuperBall-v0_1"
    model = PPO.load(run / "SuperBall-v0.zip", device="cpu")
    assert model.num_timesteps == 256 and model.n_envs == 4
    assert (run / "SuperBall-v0" / "vecnormalize.pkl").is_file()
    # (rl_zoo3 writes its config.yml as a Python OrderedDict, which safe_load refuses)
    assert "- MlpPolicy" in (run / "SuperBall-v0" / "config.yml").read_text()


@pytest.mark.slow
def test_rl_zoo3_trains_mdgps_through_the_launcher(tmp_path):
    """About 30 s: two MDGPS iterations of 6 faces x 2 samples x 20 steps."""
    pytest.importorskip("rl_zoo3")
    from sb3_mdgps.mdgps import MDGPS

    _run(["sb3_mdgps.zoo.rl_zoo3_train", "--algo", "mdgps", "--env", "SuperBall-v0",
          "--conf-file", "zoo_configs/mdgps.yml", "-n", "480", "-params", "n_samples:2",
          "segment_steps:20", "n_segments:1", "policy_train_steps:20"], tmp_path)
    model = MDGPS.load(tmp_path / "logs" / "mdgps" / "SuperBall-v0_1" / "SuperBall-v0.zip",
                       device="cpu")
    assert model.num_timesteps == 480 and model.n_samples == 2
