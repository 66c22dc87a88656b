"""The agents x scenarios runner, its writers and plots (on the closed-form roller)."""

import csv
import io
import json
from dataclasses import dataclass

import numpy as np
import pytest
from eval_envs import ROLLER

from sb3_mdgps.agents import ConstantAgent
from sb3_mdgps.evaluation import AgentSpec, EvalScenario, Table, run_table
from sb3_mdgps.evaluation.agents import discover_specs
from sb3_mdgps.evaluation.paper import paper_value
from sb3_mdgps.evaluation.plots import plot_com_paths, plot_table_bars


@dataclass(frozen=True)
class ConstantSpec(AgentSpec):
    """A picklable spec of a constant-velocity agent (the roller's "baseline")."""

    velocity: tuple[float, float] = (0.0, 0.0)
    kind: str = "do_nothing"

    def build(self):
        return ConstantAgent(self.velocity)


SPECS = [
    ConstantSpec("hand_engineered", velocity=(0.5, 0.0), skip=("slippy",)),
    ConstantSpec("mdgps_full_6", velocity=(0.2, 0.1)),
]
# named like Table I rows so the paper's figures line up
SCENARIOS = [EvalScenario("normal", {}, ROLLER), EvalScenario("slippy", {"slip": 0.02}, ROLLER)]


@pytest.fixture(scope="module")
def table():
    return run_table(SPECS, SCENARIOS, n_trials=3, seconds=2.0, seed=1, workers=1, progress=False)


def test_cells_hold_the_closed_form_distances(table):
    assert table.cells[("hand_engineered", "normal")].mean_distance == pytest.approx(1.0)
    assert table.cells[("mdgps_full_6", "normal")].mean_distance == pytest.approx(0.4)
    assert ("hand_engineered", "slippy") not in table.cells  # skipped
    assert len(table.cells[("mdgps_full_6", "slippy")].trials) == 3


def test_worker_count_does_not_change_the_table(table):
    two = run_table(SPECS, SCENARIOS, n_trials=3, seconds=2.0, seed=1, workers=2, progress=False)
    assert two.cells.keys() == table.cells.keys()
    for key, cell in table.cells.items():
        for a, b in zip(cell.trials, two.cells[key].trials, strict=True):
            assert (a.trial, a.seed) == (b.trial, b.seed)
            np.testing.assert_array_equal(a.com_path, b.com_path)


def test_markdown_has_every_cell_and_the_paper_on_request(table):
    md = table.to_markdown()
    assert "| Normal conditions | 1.00 ± 0.00 | 0.40 ± 0.00 |" in md
    assert "n/a" in md and "paper" not in md
    with_paper = table.to_markdown(paper=True)
    mean, std = paper_value("hand_engineered", "normal")
    assert f"1.00 ± 0.00 (paper {mean:.2f} ± {std:.2f})" in with_paper


def test_csv_and_json_carry_the_same_numbers(table):
    rows = list(csv.DictReader(io.StringIO(table.to_csv(paper=True))))
    assert len(rows) == 3
    by_key = {(r["agent"], r["scenario"]): r for r in rows}
    assert float(by_key[("mdgps_full_6", "normal")]["mean_distance"]) == pytest.approx(0.4)
    assert float(by_key[("mdgps_full_6", "normal")]["paper_mean"]) == pytest.approx(25.307)
    doc = json.loads(table.to_json())
    assert len(doc["trials"]) == 9 and doc["config"]["seed"] == 1


def test_save_and_load_round_trip(table, tmp_path):
    written = table.save(tmp_path, paper=True)
    assert {p.name for p in written} == {
        "table1.md", "table1.csv", "table1.json", "table1_paths.npz"
    }
    back = Table.load(tmp_path)
    assert back.agents == table.agents and back.scenarios == table.scenarios
    for key, cell in table.cells.items():
        np.testing.assert_array_equal(back.cells[key].distances, cell.distances)
        np.testing.assert_array_equal(back.cells[key].trials[2].com_path, cell.trials[2].com_path)


def test_plots_are_written(table, tmp_path):
    for path in (
        plot_com_paths(table, tmp_path / "paths.png"),
        plot_table_bars(table, tmp_path / "bars.png"),
    ):
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match="'uphill'"):
        plot_com_paths(table, tmp_path / "none.png", scenario="uphill")


def test_blown_up_trials_are_flagged_not_averaged(tmp_path):
    boom = EvalScenario("boom", {"blowup_step": 5}, ROLLER)
    scenarios = [EvalScenario("normal", {}, ROLLER), boom]
    table = run_table(SPECS[:1], scenarios, n_trials=2, seconds=1.0, workers=1, progress=False)
    assert table.cells[("hand_engineered", "boom")].n_diverged == 2
    assert table.cells[("hand_engineered", "normal")].n_diverged == 0
    md = table.to_markdown()
    assert "| boom | diverged (2/2 trials) |" in md and "-99" not in md
    assert json.loads(table.to_json())["cells"][1]["n_diverged"] == 2
    plot_table_bars(table, tmp_path / "bars.png")


def test_bad_table_requests_are_named(tmp_path):
    with pytest.raises(ValueError, match="unique"):
        run_table([SPECS[0], SPECS[0]], SCENARIOS, n_trials=1, seconds=0.5, progress=False)
    with pytest.raises(ValueError, match="workers"):
        run_table(SPECS, SCENARIOS, n_trials=1, seconds=0.5, workers=0, progress=False)
    with pytest.raises(ValueError, match="'teleport'"):
        AgentSpec("x", "teleport")
    with pytest.raises(FileNotFoundError, match="missing"):
        discover_specs(tmp_path / "missing")
