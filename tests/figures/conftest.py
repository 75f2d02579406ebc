"""Two small warehouses for the figure tests.

The warehouse engineer's synthetic one (no intervals) and a hand-made one that also holds an
`intervals` table.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.figures.handmade_warehouse import build_handmade_warehouse


@pytest.fixture(scope="session")
def synthetic_db(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Synthetic warehouse: 2 sizes x 2 runs x 8 scenarios, the whole settings grid."""
    from warehouse.synthetic import build_synthetic_warehouse

    return build_synthetic_warehouse(tmp_path_factory.mktemp("wh") / "synthetic.duckdb", 2, (1000, 5000), 8)


@pytest.fixture(scope="session")
def handmade_db(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Hand-made warehouse with fixed-run and seed-t intervals."""
    return build_handmade_warehouse(tmp_path_factory.mktemp("hand") / "handmade.duckdb")
