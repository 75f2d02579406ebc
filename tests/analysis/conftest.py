"""Small array fixtures (no warehouse) and one tiny synthetic warehouse shared by the module tests."""

from __future__ import annotations

import numpy as np
import polars as pl
import pytest

from analysis.data import Axes

MATCHING_SMALL_TAUS = (0.5, 1.0, 1.5, 2.0, 4.0)


def make_axes(n_per_size: int = 3, n_scen: int = 8, taus=MATCHING_SMALL_TAUS) -> Axes:
    """Axes with lambda-1 base settings at the given taus (kind 'matching' except grid taus)."""
    settings = pl.DataFrame(
        {
            "setting_id": [f"tau{t:g}-lam1-fp1-h6" for t in taus],
            "tau_m": list(taus),
            "coupling_lambda": [1.0] * len(taus),
            "footprint_scale": [1.0] * len(taus),
            "horizon_s": [6.0] * len(taus),
            "kind": ["matching" if t == 1.5 else "grid" for t in taus],
        }
    )
    sizes = np.repeat([1000, 5000], n_per_size)
    return Axes(
        settings=settings,
        run_ids=tuple(f"n{s}-s{k}" for s, k in zip(sizes, list(range(n_per_size)) * 2, strict=True)),
        train_size=sizes.astype(np.int64),
        seed=np.tile(np.arange(n_per_size), 2).astype(np.int64),
        scenario_ids=tuple(f"syn-{j:03d}" for j in range(n_scen)),
        strata=("a", "b"),
        stratum_code=(np.arange(n_scen) % 2).astype(np.int64),
    )


@pytest.fixture(scope="session")
def tiny_warehouse(tmp_path_factory):
    """A synthetic warehouse: 2 sizes x 2 runs, 10 scenarios, the settings every table needs."""
    from planner.settings import study_settings  # test fixture only: the analysis never imports planner
    from warehouse.synthetic import build_synthetic_warehouse

    keep = {
        "tau1-lam1-fp1-h6", "tau4-lam1-fp1-h6", "tau1-lam0-fp1-h6", "tau2-lam1-fp1-h6", "tau1.5-lam1-fp1-h6",
        "tau0.5-lam1-fp1-h6", "tau1-lam1-fp0.8-h6", "tau1-lam1-fp1-h2",
    }  # fmt: skip
    chosen = [s for s in study_settings() if s.setting_id in keep]
    path = tmp_path_factory.mktemp("wh") / "results.duckdb"
    build_synthetic_warehouse(
        path, n_runs_per_size=2, train_sizes=(1000, 5000), n_scenarios=10, settings=chosen, seed=3
    )
    return path
