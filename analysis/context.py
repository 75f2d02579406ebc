"""Everything one analysis pass reads from the warehouse, loaded once, plus its bootstrap draws."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from analysis.bootstrap import DEFAULT_REPLICATES, DEFAULT_SEED
from analysis.data import (
    ConcentrationCells,
    StudyCells,
    connect_read_only,
    load_concentration_cells,
    load_study_cells,
)
from analysis.estimands import Resamples, draw_resamples


@dataclass(frozen=True)
class AnalysisContext:
    """Cells of every setting, run and scenario, and the draws shared by every estimand."""

    db_path: Path
    cells: StudyCells
    concentration: ConcentrationCells
    resamples: Resamples


def load_context(
    db_path: str | Path, replicates: int = DEFAULT_REPLICATES, seed: int = DEFAULT_SEED
) -> AnalysisContext:
    """Read the cells through a read-only connection (closed again) and draw the resamples."""
    con = connect_read_only(db_path)
    try:
        cells = load_study_cells(con)
        concentration = load_concentration_cells(con, cells.axes)
    finally:
        con.close()
    return AnalysisContext(Path(db_path), cells, concentration, draw_resamples(cells.axes, replicates, seed))
