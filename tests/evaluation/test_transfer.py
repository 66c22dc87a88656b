"""The real-robot trial's command (``python -m sb3_mdgps.evaluation.transfer``) on a tiny
budget: every file it promises, the paper's trials beside ours, nothing machine-specific."""

import json

import numpy as np
import pytest

from sb3_mdgps.evaluation.table import Table
from sb3_mdgps.evaluation.transfer import PAPER_REAL_ROBOT, main


def test_transfer_command_writes_the_trial(tmp_path, capsys):
    out = tmp_path / "transfer"
    assert main(["--agents", "hand_engineered", "do_nothing", "--trials", "2",
                 "--seconds", "1", "--out", str(out), "--no-progress"]) == 0
    for name in ("transfer.md", "transfer.csv", "transfer.json", "transfer_paths.npz",
                 "trials.md", "com_paths.png"):
        assert (out / name).is_file(), name
    table = Table.load(out, stem="transfer")
    assert table.scenarios == ["hardware", "lagged", "normal"]
    assert table.agents == ["hand_engineered", "do_nothing"]
    for cell in table.cells.values():
        assert [t.trial for t in cell.trials] == [0, 1]
        assert all(t.seconds == pytest.approx(1.0) for t in cell.trials)
    # doing nothing goes nowhere on either robot; the gait moves on both
    assert np.allclose(table.cells[("do_nothing", "hardware")].straight_distances, 0.0,
                       atol=0.01)
    doc = json.loads((out / "transfer.json").read_text())
    assert doc["config"]["paper_real_robot"]["straight_distances"] == list(PAPER_REAL_ROBOT)
    assert doc["config"]["commands"][0].startswith("python -m sb3_mdgps.evaluation.transfer ")
    trials = (out / "trials.md").read_text()
    assert "| paper: limited policy | real SUPERball | 12 | 9 |" in trials
    assert "| hand_engineered | hardware stand-in |" in trials
    assert "| do_nothing | training robot |" in trials
    assert "| hand_engineered | training robot, lagged |" in trials


def test_transfer_command_rejects_unknown_agents(tmp_path):
    with pytest.raises(SystemExit):
        main(["--agents", "nobody", "--out", str(tmp_path)])
