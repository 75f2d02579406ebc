"""The paper's cell style: number formats and the five display tables built from tidy frames."""

from __future__ import annotations

import polars as pl

from analysis.paper_style import (
    MINUS,
    aggregate_cells,
    estimate_interval,
    matching_path_cells,
    rate_and_effect,
    run_effects_cells,
    sensitivities_cells,
    signed,
)
from analysis.render import to_latex


def test_cells_read_like_the_paper():
    assert rate_and_effect(0.034, -0.026) == f"3.4% / {MINUS}0.026"
    assert estimate_interval(-0.336, -0.528, -0.144) == f"{MINUS}0.336 [{MINUS}0.528, {MINUS}0.144]"
    assert estimate_interval(0.112, -0.094, 0.308) == f"0.112 [{MINUS}0.094, 0.308]"
    assert signed(-0.0004) == "0.000"  # no negative zero
    assert signed(float("nan")) == "" and estimate_interval(0.5, None, 1.0) == "0.500"


def test_latex_turns_the_typographic_minus_into_math():
    frame = pl.DataFrame({"τ = 1": [estimate_interval(-0.336, -0.528, -0.144)]})
    tex = to_latex(frame, "c")
    assert "$-$0.336 [$-$0.528, $-$0.144]" in tex and r"$\tau$ = 1" in tex and MINUS not in tex


def test_aggregate_and_run_effect_cells_take_the_right_columns():
    aggregate = pl.DataFrame(
        {"tau_m": [4.0], "train_size": [1000], "selection_change_rate": [0.034], "regret_diff": [-0.026],
         "crossed_lo": [-0.233], "crossed_hi": [0.179], "stratified_lo": [-0.3], "stratified_hi": [0.2],
         "seed_t_lo": [-0.156], "seed_t_hi": [0.104]}
    )  # fmt: skip
    row = aggregate_cells(aggregate).row(0)
    assert row == ("τ = 4", "1,000", f"3.4% / {MINUS}0.026", f"[{MINUS}0.233, 0.179]",
                   f"[{MINUS}0.300, 0.200]", f"[{MINUS}0.156, 0.104]")  # fmt: skip
    runs = pl.DataFrame(
        {"run_id": ["n1000-s17"], "train_size": [1000], "tau4_regret_diff": [-0.239], "tau4_lo": [-0.455],
         "tau4_hi": [-0.057], "tau1_regret_diff": [-0.601], "tau1_lo": [-1.104], "tau1_hi": [-0.133]}
    )  # fmt: skip
    cells = run_effects_cells(runs)
    assert cells.columns == ["Run", "τ = 4", "τ = 1"]
    assert cells.row(0)[2] == f"{MINUS}0.601 [{MINUS}1.104, {MINUS}0.133]"


def test_sensitivity_and_path_cells_put_training_sizes_in_columns_and_use_seed_t_or_crossed():
    sens = pl.DataFrame(
        {"sweep": ["footprint"] * 3, "setting_id": ["fp0.8"] * 3, "tau_m": [1.0] * 3,
         "footprint_scale": [0.8] * 3, "horizon_s": [6.0] * 3, "train_size": [None, 1000, 5000],
         "regret_diff": [None, -0.788, -1.016], "regret_diff_seed_t_lo": [None, -1.185, -1.506],
         "regret_diff_seed_t_hi": [None, -0.391, -0.525], "regret_diff_crossed_lo": [None, -9.0, -9.0],
         "regret_diff_crossed_hi": [None, 9.0, 9.0]}
    )  # fmt: skip
    cells = sensitivities_cells(sens)
    assert cells.columns == ["Sensitivity", "Setting", "1,000 scenes", "5,000 scenes"]
    assert cells.row(0) == ("Footprint scale", "0.8×", f"{MINUS}0.788 [{MINUS}1.185, {MINUS}0.391]",
                            f"{MINUS}1.016 [{MINUS}1.506, {MINUS}0.525]")  # fmt: skip
    path = pl.DataFrame(
        {"component": ["matching_total", "matching_path", "matching_residual"], "train_size": [1000] * 3,
         "estimate": [-0.336, -0.448, 0.112], "crossed_lo": [-0.782, -0.871, -0.094],
         "crossed_hi": [0.098, -0.055, 0.308], "seed_t_lo": [-1.0] * 3, "seed_t_hi": [1.0] * 3}
    )  # fmt: skip
    shown = matching_path_cells(path)
    assert shown["1,000 scenes"].to_list() == [
        f"{MINUS}0.336 [{MINUS}0.782, 0.098]", f"{MINUS}0.448 [{MINUS}0.871, {MINUS}0.055]",
        f"0.112 [{MINUS}0.094, 0.308]",
    ]  # fmt: skip
