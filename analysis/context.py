"""What one analysis pass reads from the warehouse, each part loaded once and only when asked for.

The study cells (`mart_scenario_effects`) and the bootstrap draws are loaded at once; the
concentration cells (`mart_scenario_concentration`) only on first use, so `python -m analysis.funnel`
or `effects` never reads them.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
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
    resamples: Resamples

    @cached_property
    def concentration(self) -> ConcentrationCells:
        """Candidate-averaged concentration on the cells' axes, read on first use (then kept)."""
        con = connect_read_only(self.db_path)
        try:
            return load_concentration_cells(con, self.cells.axes)
        finally:
            con.close()


def load_context(
    db_path: str | Path, replicates: int = DEFAULT_REPLICATES, seed: int = DEFAULT_SEED
) -> AnalysisContext:
    """Read the study cells through a read-only connection (closed again) and draw the resamples."""
    con = connect_read_only(db_path)
    try:
        cells = load_study_cells(con)
    finally:
        con.close()
    return AnalysisContext(Path(db_path), cells, draw_resamples(cells.axes, replicates, seed))
