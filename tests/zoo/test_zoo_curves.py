"""Learning-curve arithmetic: crossings, medians over seeds, interpolation, tables."""

from __future__ import annotations

import numpy as np
import pytest

from sb3_mdgps.zoo.callbacks import load_evaluations, save_evaluations, truncate_evaluations
from sb3_mdgps.zoo.curves import (
    AlgoSummary,
    Curve,
    markdown_curve_table,
    markdown_table,
    median_or_none,
    on_grid,
    seconds_to_reach,
    steps_to_reach,
)


def _curve(means, steps=None, label="run", trials=2):
    means = np.asarray(means, dtype=np.float64)
    steps = np.arange(len(means)) * 100 if steps is None else np.asarray(steps)
    spread = np.linspace(-0.5, 0.5, trials)  # trials average to the given means
    return Curve(label, steps, steps / 10.0, means[:, None] + spread[None, :])


def test_first_evaluation_at_or_above_the_reference():
    c = _curve([0.0, 1.0, 3.0, 2.0, 5.0])
    assert steps_to_reach(c, 2.5) == 200
    assert steps_to_reach(c, 3.0) == 200  # "at or above"
    assert steps_to_reach(c, -1.0) == 0
    assert steps_to_reach(c, 5.1) is None
    assert seconds_to_reach(c, 2.5) == pytest.approx(20.0)


def test_median_counts_unreached_seeds_as_infinitely_late():
    assert median_or_none([100, 300, 200]) == 200
    assert median_or_none([100, None, 300]) == 300  # [100, 300, inf]
    assert median_or_none([100, None]) is None  # half never got there
    assert median_or_none([]) is None


def test_interpolation_on_a_grid_is_exact_for_linear_curves_and_nan_outside():
    c = _curve([0.0, 2.0, 4.0], steps=[0, 100, 200])
    grid = np.array([0.0, 50.0, 150.0, 200.0, 250.0])
    got = on_grid([c], grid)[0]
    np.testing.assert_allclose(got[:4], [0.0, 1.0, 3.0, 4.0])
    assert np.isnan(got[4])
    np.testing.assert_allclose(on_grid([c], np.array([5.0]), "walltime")[0], [1.0])


def test_curves_reject_inconsistent_data():
    with pytest.raises(ValueError, match="timesteps must increase"):
        Curve("x", np.array([0, 0]), np.zeros(2), np.zeros((2, 1)))
    with pytest.raises(ValueError, match="matching lengths"):
        Curve("x", np.array([0, 1]), np.zeros(3), np.zeros((2, 1)))


def test_tables_report_seeds_and_reach():
    fast = AlgoSummary("fast", (_curve([0, 3, 4], label="a"), _curve([0, 2, 5], label="b")), 2.5)
    slow = AlgoSummary("slow", (_curve([0, 1, 1], label="c"), _curve([0, 1, 3], label="d")), 2.5)
    table = markdown_table([fast, slow], seconds=60)
    assert "| fast | 2 | 200 |" in table
    assert "4.50 ± 0.50" in table  # final distances 4 and 5
    assert "150 (2/2 seeds)" in table  # reached at 100 and 200 steps
    assert "not reached (1/2 seeds)" in table
    d = fast.to_dict()
    assert d["steps_to_reference"] == [100, 200] and d["median_steps_to_reference"] == 150
    curves = markdown_curve_table([fast, slow], np.array([0.0, 100.0, 200.0]))
    assert "| 100 | 2.50 ± 0.50 | 1.00 ± 0.00 |" in curves


def test_evaluations_file_round_trip_and_truncation(tmp_path):
    path = tmp_path / "evaluations.npz"
    assert load_evaluations(path) == {}
    evals = {"timesteps": np.array([0, 10, 20]), "results": np.arange(6.0).reshape(3, 2)}
    save_evaluations(path, evals)
    back = load_evaluations(path)
    np.testing.assert_array_equal(back["results"], evals["results"])
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left behind
    cut = truncate_evaluations(back, 10)
    np.testing.assert_array_equal(cut["timesteps"], [0, 10])
    assert cut["results"].shape == (2, 2)
