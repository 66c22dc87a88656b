"""Harness evaluations during training and the benchmark, on SuperBall-v0 with tiny budgets."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from sb3_mdgps.evaluation import evaluate
from sb3_mdgps.zoo.agent import load_run_agent
from sb3_mdgps.zoo.benchmark import BenchmarkSpec, run_benchmark, summarize
from sb3_mdgps.zoo.callbacks import EVAL_KEYS, load_evaluations
from sb3_mdgps.zoo.cli import main
from sb3_mdgps.zoo.runs import find_run
from sb3_mdgps.zoo.train import TrainOptions, eval_scenario, train

#: Tiny configs: 8-step PPO rollouts, SAC learning from step 8; 0.3-s evaluation trials.
TINY = {
    "ppo": {"SuperBall-v0": {"n_timesteps": 16, "n_steps": 8, "batch_size": 8, "n_epochs": 1,
                             "normalize": True, "policy_kwargs": "dict(net_arch=[8])"}},
    "sac": {"SuperBall-v0": {"n_timesteps": 16, "learning_starts": 8, "batch_size": 8,
                             "buffer_size": 100, "policy_kwargs": "dict(net_arch=[8])"}},
}


@pytest.fixture
def conf_dir(tmp_path):
    d = tmp_path / "conf"
    d.mkdir()
    for algo, data in TINY.items():
        (d / f"{algo}.yml").write_text(yaml.safe_dump(data))
    return d


def test_evaluations_are_the_harness_on_the_trained_policy(tmp_path, conf_dir):
    opts = TrainOptions(algo="ppo", conf=str(conf_dir / "ppo.yml"), n_timesteps=16,
                        log_folder=str(tmp_path), eval_freq=8, eval_trials=2, eval_seconds=0.3,
                        eval_seed=5, verbose=0)
    paths = train(opts)
    evals = load_evaluations(paths.evaluations)
    assert set(evals) == set(EVAL_KEYS)
    np.testing.assert_array_equal(evals["timesteps"], [0, 8, 16])
    assert evals["results"].shape == (3, 2) and (evals["ep_lengths"] == 3).all()
    assert np.all(np.diff(evals["walltime"]) > 0)
    assert np.all(evals["max_tension"] > 0)
    # the last evaluation is what the harness measures for the saved model (same trials;
    # the saved VecNormalize statistics are those the policy was evaluated with)
    agent = load_run_agent(paths)
    assert agent.obs_normalizer is not None
    again = evaluate(agent, eval_scenario("SuperBall-v0", None), n_trials=2, seconds=0.3, seed=5)
    np.testing.assert_allclose(again.distances, evals["results"][-1], rtol=0, atol=1e-12)


def test_best_model_is_the_best_evaluation(tmp_path, conf_dir, capsys):
    opts = TrainOptions(algo="ppo", conf=str(conf_dir / "ppo.yml"), n_timesteps=32,
                        log_folder=str(tmp_path), eval_freq=8, eval_trials=2, eval_seconds=0.3,
                        eval_seed=5, save_freq=8, verbose=0)
    paths = train(opts)
    evals = load_evaluations(paths.evaluations)
    means = evals["results"].mean(axis=1)
    best = int(np.argmax(means))  # the first of equal bests, as a strict ">" keeps it
    assert paths.best_model.is_file() and paths.best_vecnormalize.is_file()
    scen = eval_scenario("SuperBall-v0", None)
    again = evaluate(load_run_agent(paths, "best"), scen, n_trials=2, seconds=0.3, seed=5)
    np.testing.assert_allclose(again.distances, evals["results"][best], rtol=0, atol=1e-12)
    step = int(evals["timesteps"][best])
    if step > 0:  # the same model as the checkpoint taken at that evaluation
        at_best = evaluate(load_run_agent(paths, step), scen, n_trials=2, seconds=0.3, seed=5)
        np.testing.assert_array_equal(at_best.distances, again.distances)
    assert main(["evaluate", "--algo", "ppo", "-f", str(tmp_path), "--load-best",
                 "--n-trials", "1", "--seconds", "0.2"]) == 0
    with pytest.raises(ValueError, match="'bets'"):
        load_run_agent(paths, "bets")


def test_exported_policy_is_the_runs_best_model(tmp_path, conf_dir):
    from sb3_mdgps.evaluation.agents import discover_specs

    opts = TrainOptions(algo="ppo", conf=str(conf_dir / "ppo.yml"), n_timesteps=24,
                        log_folder=str(tmp_path), eval_freq=8, eval_trials=2, eval_seconds=0.3,
                        eval_seed=5, verbose=0)
    paths = train(opts)
    models = tmp_path / "models"
    assert main(["export", "--algo", "ppo", "-f", str(tmp_path), "--load-best",
                 "--out", str(models / "ppo_best")]) == 0
    assert (models / "ppo_best_vecnormalize.pkl").is_file()
    (spec,) = discover_specs(models)
    assert spec.kind == "policy"
    scen = eval_scenario("SuperBall-v0", None)
    exported = evaluate(spec.build(), scen, n_trials=2, seconds=0.3, seed=5)
    best = evaluate(load_run_agent(paths, "best"), scen, n_trials=2, seconds=0.3, seed=5)
    np.testing.assert_array_equal(exported.distances, best.distances)
    assert main(["export", "--algo", "ppo", "-f", str(tmp_path), "--load-best",
                 "--load-checkpoint", "8", "--out", str(models / "x")]) == 2


def test_evaluate_subcommand_writes_the_trials(tmp_path, conf_dir, capsys):
    train(TrainOptions(algo="sac", conf=str(conf_dir / "sac.yml"), n_timesteps=16,
                       log_folder=str(tmp_path), save_freq=8, verbose=0))
    out = tmp_path / "eval.json"
    code = main(["evaluate", "--algo", "sac", "-f", str(tmp_path), "--load-checkpoint", "8",
                 "--n-trials", "1", "--seconds", "0.2", "--out", str(out)])
    assert code == 0
    record = json.loads(out.read_text())
    assert record["model"] == "checkpoint 8" and len(record["trials"]) == 1
    assert record["trials"][0]["seconds"] == pytest.approx(0.2)
    assert "sac/SuperBall-v0_1 on normal" in capsys.readouterr().out
    code = main(["evaluate", "--algo", "sac", "-f", str(tmp_path), "--load-checkpoint", "9"])
    assert code == 2
    assert "checkpoints at steps: [8, 16]" in capsys.readouterr().err


def test_benchmark_runs_every_algo_and_seed_and_writes_curves(tmp_path, conf_dir):
    spec = BenchmarkSpec(algos=("ppo", "sac"), budget=16, seeds=(0, 1), eval_freq=8,
                         eval_trials=1, eval_seconds=0.3, conf_dir=str(conf_dir))
    out = tmp_path / "bench"
    summary = run_benchmark(spec, out, command="test")
    manifest = json.loads((out / "benchmark.json").read_text())
    assert {a: len(r) for a, r in manifest["runs"].items()} == {"ppo": 2, "sac": 2}
    ref = manifest["reference"]
    assert ref["agent"] == "hand_engineered" and ref["n_trials"] == 1
    for algo in ("ppo", "sac"):
        for seed, run in zip((0, 1), manifest["runs"][algo], strict=True):
            args = yaml.safe_load((find_run(out / "runs", algo, "SuperBall-v0",
                                            int(run.rsplit("_", 1)[1])).args).read_text())
            assert args["seed"] == seed and args["n_timesteps"] == 16
    by_algo = {a["algo"]: a for a in summary["algos"]}
    assert by_algo["ppo"]["env_steps"] == [16, 16] and by_algo["sac"]["env_steps"] == [16, 16]
    for f in ("learning_curves.png", "summary.md", "summary.json"):
        assert (out / f).stat().st_size > 0
    text = (out / "summary.md").read_text()
    assert "| ppo | 2 | 16 |" in text and "| sac | 2 | 16 |" in text
    # plot again from the manifest alone, with a reference every run reaches
    again = summarize(out, reference=-1e9)
    assert all(a["steps_to_reference"] == [0, 0] for a in again["algos"])


def test_plot_pools_runs_given_under_one_name_as_seeds(tmp_path, capsys):
    from sb3_mdgps.zoo.callbacks import save_evaluations

    for name, level in (("a0", 1.0), ("a1", 3.0), ("b0", 5.0)):
        (tmp_path / name).mkdir()
        save_evaluations(tmp_path / name / "evaluations.npz", {
            "timesteps": np.array([0, 10]), "results": np.array([[0.0, 0.0], [level, level]]),
            "ep_lengths": np.full((2, 2), 600), "walltime": np.array([0.0, 5.0]),
            "max_tension": np.zeros((2, 2)),
        })
    out = tmp_path / "plot"
    assert main(["plot", "--out", str(out), "--reference", "2", "--runs",
                 f"a:{tmp_path / 'a0'}", f"a:{tmp_path / 'a1'}", f"b:{tmp_path / 'b0'}"]) == 0
    by_algo = {a["algo"]: a for a in json.loads((out / "summary.json").read_text())["algos"]}
    assert len(by_algo["a"]["env_steps"]) == 2 and len(by_algo["b"]["env_steps"]) == 1
    assert "| a | 2 |" in (out / "summary.md").read_text()
    # a row every 5 steps: 0, 5 (halfway: the mean of the two seeds' 0.5 and 1.5 m) and 10
    assert main(["plot", "--out", str(out), "--grid-step", "5", "--runs",
                 f"a:{tmp_path / 'a0'}", f"a:{tmp_path / 'a1'}"]) == 0
    rows = [line for line in (out / "summary.md").read_text().splitlines()
            if line.startswith("| 5 |")]
    assert rows == ["| 5 | 1.00 ± 0.50 |"]
    assert main(["plot", "--out", str(out), "--grid-step", "0", "--runs",
                 f"a:{tmp_path / 'a0'}"]) == 2
    assert "grid_step must be an integer >= 1" in capsys.readouterr().err


def test_bad_benchmark_settings_fail_before_training(tmp_path, conf_dir):
    spec = BenchmarkSpec(algos=("ppo", "ddpg"), budget=16, seeds=(0,), conf_dir=str(conf_dir))
    with pytest.raises(ValueError, match="unknown algo 'ddpg'"):
        run_benchmark(spec, tmp_path / "b")
    spec = BenchmarkSpec(algos=("ppo",), variants={"sac": "quick"}, conf_dir=str(conf_dir))
    with pytest.raises(ValueError, match=r"variants given for algos not benchmarked: \['sac'\]"):
        run_benchmark(spec, tmp_path / "b")
    assert not (tmp_path / "b" / "runs").exists()


def test_resume_drops_evaluations_after_the_checkpoint_and_continues_them(tmp_path, conf_dir):
    from stable_baselines3.common.callbacks import BaseCallback

    from sb3_mdgps.zoo.train import resume

    class Crash(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps >= 25:
                raise RuntimeError("simulated interruption")
            return True

    opts = TrainOptions(algo="ppo", conf=str(conf_dir / "ppo.yml"), n_timesteps=32,
                        log_folder=str(tmp_path), eval_freq=8, save_freq=16, eval_trials=1,
                        eval_seconds=0.2, verbose=0)
    with pytest.raises(RuntimeError, match="simulated interruption"):
        train(opts, extra_callbacks=[Crash()])
    paths = find_run(tmp_path, "ppo", "SuperBall-v0")
    before = load_evaluations(paths.evaluations)
    np.testing.assert_array_equal(before["timesteps"], [0, 8, 16, 24])
    assert paths.checkpoints() == [16]
    resume(tmp_path, "ppo", "SuperBall-v0")
    after = load_evaluations(paths.evaluations)
    # the evaluation at 24 belonged to the lost continuation: it is measured again
    np.testing.assert_array_equal(after["timesteps"], [0, 8, 16, 24, 32])
    np.testing.assert_array_equal(after["results"][:3], before["results"][:3])
    assert np.all(np.diff(after["walltime"]) > 0)


def test_merge_joins_parts_run_apart_and_a_training_run_of_the_same_protocol(tmp_path, conf_dir):
    def spec(algos, seeds, **kw):
        return BenchmarkSpec(algos=algos, budget=16, seeds=seeds, eval_freq=8, eval_trials=1,
                             eval_seconds=0.3, conf_dir=str(conf_dir), **kw)

    run_benchmark(spec(("sac",), (1,)), tmp_path / "a", command="part a")
    run_benchmark(spec(("ppo",), (0, 1)), tmp_path / "b", command="part b")
    extra = train(spec(("sac",), (0,)).options("sac", 0, tmp_path / "extra"))
    out = tmp_path / "merged"
    assert main(["benchmark", "--merge", str(tmp_path / "a"), str(tmp_path / "b"),
                 "--add-runs", f"sac:{extra.root}", "--out", str(out)]) == 0
    manifest = json.loads((out / "benchmark.json").read_text())
    assert manifest["spec"]["algos"] == ["sac", "ppo"] and manifest["spec"]["seeds"] == [0, 1]
    assert manifest["runs"]["sac"][0] == str(extra.root)  # seeds ascending within an algo
    assert [p["command"] for p in manifest["parts"]] == ["part a", "part b"]
    by_algo = {a["algo"]: a for a in json.loads((out / "summary.json").read_text())["algos"]}
    assert by_algo["ppo"]["env_steps"] == [16, 16] and by_algo["sac"]["env_steps"] == [16, 16]
    text = (out / "summary.md").read_text()
    assert "part a\npart b\npython -m sb3_mdgps.zoo benchmark --merge" in text
    assert "| ppo | 2 | 16 |" in text and "| sac | 2 | 16 |" in text


def test_merge_refuses_a_seed_twice_and_a_run_of_another_protocol(tmp_path, conf_dir, capsys):
    def spec(eval_trials=1):
        return BenchmarkSpec(algos=("ppo",), budget=16, seeds=(0,), eval_freq=8,
                             eval_trials=eval_trials, eval_seconds=0.3, conf_dir=str(conf_dir))

    run_benchmark(spec(), tmp_path / "a")
    out = tmp_path / "merged"
    assert main(["benchmark", "--merge", str(tmp_path / "a"), str(tmp_path / "a"),
                 "--out", str(out)]) == 2
    assert f"ppo seed 0 is in both {tmp_path / 'a'} and {tmp_path / 'a'}" in capsys.readouterr().err
    other = train(spec(eval_trials=2).options("ppo", 1, tmp_path / "extra"))
    assert main(["benchmark", "--merge", str(tmp_path / "a"), "--add-runs",
                 f"ppo:{other.root}", "--out", str(out)]) == 2
    assert "eval_trials=2 (benchmark: 1)" in capsys.readouterr().err
    # runs alone are checked against the protocol flags (here the defaults: budget 100,000)
    assert main(["benchmark", "--add-runs", f"ppo:{other.root}", "--out", str(out)]) == 2
    assert "n_timesteps=16 (benchmark: 100000)" in capsys.readouterr().err
    assert main(["benchmark", "--up-to", "16", "--out", str(out)]) == 2
    assert "--up-to needs --merge or --add-runs" in capsys.readouterr().err
    assert not out.exists()


def test_training_runs_alone_make_a_benchmark_with_its_reference(tmp_path, conf_dir):
    spec = BenchmarkSpec(algos=("ppo", "sac"), budget=16, seeds=(0,), eval_freq=8,
                         eval_trials=1, eval_seconds=0.3, conf_dir=str(conf_dir))
    run_benchmark(spec, tmp_path / "bench")
    ppo, sac = (train(spec.options(algo, 1, tmp_path / "extra")) for algo in ("ppo", "sac"))
    out = tmp_path / "gathered"
    flags = ["--env", "SuperBall-v0", "-n", "16", "--eval-freq", "8", "--eval-trials", "1",
             "--eval-seconds", "0.3", "--conf-dir", str(conf_dir), "--out", str(out)]
    assert main(["benchmark", "--add-runs", f"sac:{sac.root}", f"ppo:{ppo.root}", *flags]) == 0
    manifest = json.loads((out / "benchmark.json").read_text())
    assert manifest["spec"]["algos"] == ["sac", "ppo"] and manifest["spec"]["seeds"] == [1]
    assert manifest["parts"] == [] and manifest["runs"]["ppo"] == [str(ppo.root)]
    # the reference is the gait on the same trials as a benchmark of this protocol measured
    ran = json.loads((tmp_path / "bench" / "benchmark.json").read_text())["reference"]
    np.testing.assert_allclose(manifest["reference"]["distances"], ran["distances"],
                               rtol=0, atol=1e-12)
    text = (out / "summary.md").read_text()
    assert "Gathered from training runs of one protocol" in text
    assert f"- ppo: training runs of the same protocol, `{ppo.root}`" in text


def test_merge_up_to_reads_longer_runs_as_the_budget_they_began_as(tmp_path, conf_dir, capsys):
    def spec(algos, budget):
        return BenchmarkSpec(algos=algos, budget=budget, seeds=(0,), eval_freq=8, eval_trials=1,
                             eval_seconds=0.3, conf_dir=str(conf_dir))

    run_benchmark(spec(("sac",), 16), tmp_path / "short")
    run_benchmark(spec(("ppo",), 32), tmp_path / "long")
    out = tmp_path / "merged"
    merge = ["benchmark", "--merge", str(tmp_path / "short"), str(tmp_path / "long"),
             "--out", str(out)]
    assert main(merge) == 2  # budgets differ
    assert "has budget=32" in capsys.readouterr().err
    assert main([*merge, "--up-to", "24"]) == 2  # the SAC part did not train that far
    assert "budget=16, less than the 24 steps" in capsys.readouterr().err
    assert not out.exists()
    # a run given an override that the entry already holds joins; one that changes it not
    same = spec(("ppo",), 32).options("ppo", 1, tmp_path / "same")
    same.hyperparams = {"n_epochs": 1}
    other = spec(("ppo",), 32).options("ppo", 2, tmp_path / "other")
    other.hyperparams = {"n_epochs": 2}
    same_run, other_run = train(same), train(other)
    assert main([*merge, "--up-to", "16", "--add-runs", f"ppo:{other_run.root}"]) == 2
    assert "hyperparams={'n_epochs': 2}" in capsys.readouterr().err
    assert main([*merge, "--up-to", "16", "--add-runs", f"ppo:{same_run.root}"]) == 0
    manifest = json.loads((out / "benchmark.json").read_text())
    assert manifest["spec"]["budget"] == 16
    assert sorted(manifest["cut_runs"].values()) == [32, 32]
    by_algo = {a["algo"]: a for a in json.loads((out / "summary.json").read_text())["algos"]}
    assert by_algo["ppo"]["env_steps"] == [16, 16] and by_algo["sac"]["env_steps"] == [16]
    full = load_evaluations(same_run.root / "evaluations.npz")
    np.testing.assert_array_equal(full["timesteps"], [0, 8, 16, 24, 32])
    assert by_algo["ppo"]["final_distance"][1] == pytest.approx(float(np.mean(full["results"][2])))
    assert "read up to the budget of 16 env steps" in (out / "summary.md").read_text()
