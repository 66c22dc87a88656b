"""Fault injection (slow): ``zoo train`` processes SIGKILLed at random moments and in the
final save, then resumed; and the README's main command stopped with SIGINT.

Every resume must succeed, the MDGPS run must end with the model of an uninterrupted run,
and after a kill in the final save ``zoo evaluate`` must name the checkpoint to load.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch as th

from sb3_mdgps.mdgps import MDGPS
from sb3_mdgps.zoo.runs import find_run, model_file_problem, run_ids
from sb3_mdgps.zoo.train import TrainOptions, train

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
ENV = "PointMass-v0"
#: Small PointMass runs with wide networks, so that a final save takes long enough to be hit.
RUNS = {
    "mdgps": (800, 80, ["n_samples:2", "segment_steps:10", "policy_train_steps:50",
                        "policy_kwargs:dict(net_arch=[1024, 1024])"]),
    "ppo": (640, 64, ["n_steps:64", "batch_size:64", "n_epochs:1",
                      "policy_kwargs:dict(net_arch=[1024, 1024])"]),
    "sac": (400, 40, ["learning_starts:100", "batch_size:16",
                      "policy_kwargs:dict(net_arch=[512, 512])"]),
}


def _env() -> dict[str, str]:
    return {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONUNBUFFERED": "1"}


def _zoo(*args: str, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "sb3_mdgps.zoo", *args], cwd=ROOT,
                            env=_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, **kw)


def _wait_for(proc: subprocess.Popen, done, timeout: float = 300.0) -> bool:
    """Poll ``done()`` every millisecond; False if the process ended first."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if done():
            return True
        if proc.poll() is not None:
            return done()
        time.sleep(0.001)
    raise TimeoutError("the run neither reached the point nor ended")


def _checkpoints(logs: Path, algo: str) -> list[int]:
    if not run_ids(logs, algo, ENV):
        return []
    return find_run(logs, algo, ENV).checkpoints()


@pytest.mark.parametrize("algo", ["mdgps", "ppo", "sac"])
def test_sigkill_at_random_moments_and_in_the_final_save_then_resume(tmp_path, algo):
    n, save_freq, hyper = RUNS[algo]
    logs = tmp_path / "logs"
    rng = np.random.default_rng(list(RUNS).index(algo))
    fresh = ["train", "--algo", algo, "--env", ENV, "-f", str(logs), "-n", str(n),
             "--save-freq", str(save_freq), "--verbose", "0", "--hyperparams", *hyper]
    resume = ["train", "--algo", algo, "--env", ENV, "-f", str(logs), "--resume"]
    kills = []
    # three kills at random moments: after a random number of further checkpoints, a random
    # fraction of a second later (inside training, an evaluation-free update, or a save)
    for _ in range(3):
        before = _checkpoints(logs, algo)
        proc = _zoo(*(resume if before else fresh))
        target = len(before) + int(rng.integers(1, 3))
        if _wait_for(proc, lambda t=target: len(_checkpoints(logs, algo)) >= t):
            time.sleep(float(rng.uniform(0.0, 0.3)))
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
            proc.wait()
            kills.append(_checkpoints(logs, algo)[-1:])
        else:
            out = proc.stdout.read()
            assert proc.returncode == 0, out  # it finished before the kill: fine
            break
    # a kill as soon as the final checkpoint exists: the final model is being written
    paths = find_run(logs, algo, ENV)
    if model_file_problem(paths.model) is not None:
        proc = _zoo(*resume)
        _wait_for(proc, lambda: (_checkpoints(logs, algo) or [0])[-1] >= n)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        assert not list(paths.root.glob("*.tmp.zip")) or model_file_problem(paths.model)
        damage = model_file_problem(paths.model)
        if damage is not None:  # killed in the final save (else just after it)
            kills.append("final save")
            ev = subprocess.run([sys.executable, "-m", "sb3_mdgps.zoo", "evaluate", "--algo",
                                 algo, "--env", ENV, "-f", str(logs)], cwd=ROOT, env=_env(),
                                capture_output=True, text=True)
            assert ev.returncode == 2, ev.stderr
            assert f"--load-checkpoint {n}" in ev.stderr and "Traceback" not in ev.stderr
            done = subprocess.run([sys.executable, "-m", "sb3_mdgps.zoo", *resume], cwd=ROOT,
                                  env=_env(), capture_output=True, text=True)
            assert done.returncode == 0, done.stdout + done.stderr
            assert "restored it from the checkpoint" in done.stdout
    assert model_file_problem(paths.model) is None
    print(f"{algo}: killed at checkpoints {kills}")
    assert len(kills) >= 3, kills
    if algo == "mdgps":
        reference = train(TrainOptions(
            algo="mdgps", env=ENV, n_timesteps=n, save_freq=0, log_folder=str(tmp_path / "ref"),
            verbose=0, hyperparams={"n_samples": 2, "segment_steps": 10,
                                    "policy_train_steps": 50,
                                    "policy_kwargs": "dict(net_arch=[1024, 1024])"}))
        got, want = MDGPS.load(paths.model), MDGPS.load(reference.model)
        assert got.iteration == want.iteration == n // save_freq
        for p, q in zip(got.policy.state_dict().values(), want.policy.state_dict().values(),
                        strict=True):
            assert th.equal(p, q)
        for c in range(4):
            np.testing.assert_array_equal(got.controllers[c][0].K, want.controllers[c][0].K)


def test_sigint_of_the_readme_command_after_its_first_iteration(tmp_path):
    """``zoo train --algo mdgps --env SuperBall-v0 -f logs``: Ctrl-C during iteration 2
    leaves the iteration-1 checkpoint and a model that ``zoo evaluate`` reads, and
    ``--resume`` continues from it (stopped again during its first iteration)."""
    logs = tmp_path / "logs"
    proc = _zoo("train", "--algo", "mdgps", "--env", "SuperBall-v0", "-f", str(logs))
    # the README run's checkpoints come every ~25,000 steps; the first iteration ends at
    # 4,500: wait for its log line, then interrupt iteration 2
    lines = []
    for line in proc.stdout:
        lines.append(line)
        if "total_timesteps" in line and "4500" in line:
            break
    time.sleep(2.0)
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    out = proc.communicate(timeout=300)[0]
    stop_s = time.monotonic() - sent
    assert proc.returncode == 130, "".join(lines) + out
    paths = find_run(logs, "mdgps", "SuperBall-v0")
    assert paths.checkpoints() == [4500]
    assert MDGPS.load(paths.model).iteration == 1
    ev = subprocess.run([sys.executable, "-m", "sb3_mdgps.zoo", "evaluate", "--algo", "mdgps",
                         "-f", str(logs), "--n-trials", "1", "--seconds", "5"], cwd=ROOT,
                        env=_env(), capture_output=True, text=True)
    assert ev.returncode == 0, ev.stderr
    assert "mdgps/SuperBall-v0_1 on normal" in ev.stdout
    proc = _zoo("train", "--algo", "mdgps", "--env", "SuperBall-v0", "-f", str(logs),
                "--resume")
    for line in proc.stdout:
        if "total_timesteps" in line and "9000" in line:
            break
    time.sleep(2.0)
    proc.send_signal(signal.SIGINT)
    out = proc.communicate(timeout=300)[0]
    assert proc.returncode == 130, out
    assert paths.checkpoints() == [4500, 9000]
    assert MDGPS.load(paths.model).iteration == 2
    print(f"SIGINT to exit: {stop_s:.1f} s; evaluate: {ev.stdout.strip().splitlines()[-1]}")
