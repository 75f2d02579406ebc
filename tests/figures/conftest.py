"""Two test warehouses for the figure tests: one as ingest leaves it, one after the analysis ran.

Both hold the whole settings grid and 2 sizes x 2 runs of 8 evaluation scenes; the second is a copy
of the first with the `intervals` the analysis writes back.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from tests.support.warehouse_builder import build_warehouse, write_analysis_intervals


@pytest.fixture(scope="session")
def warehouse_db(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Evaluated warehouse without intervals: 2 sizes x 2 runs x 8 scenes, the whole settings grid."""
    return build_warehouse(tmp_path_factory.mktemp("wh") / "warehouse.duckdb", n_scenarios=8, seed=1)


@pytest.fixture(scope="session")
def intervals_db(warehouse_db: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The same warehouse after `analysis.tables` wrote its fixed-run, crossed and seed-t intervals."""
    path = tmp_path_factory.mktemp("intervals") / "warehouse.duckdb"
    shutil.copy(warehouse_db, path)
    _mark_worlds(path)
    write_analysis_intervals(path, replicates=100)
    return path


def _mark_worlds(path: Path) -> None:
    """Known-truth kinds for the known-truth figure: the 1k runs learned at coupling 0, the 5k at 1."""
    from warehouse.connection import connect

    con = connect(path)
    try:
        con.execute(
            "insert into run_forecasters select run_id, 'learned', "
            "case when train_size = 1000 then 0.0 else 1.0 end from runs"
        )
    finally:
        con.close()
