"""Every figure of one warehouse, written under one folder; one whose data is missing is skipped."""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import duckdb

from figures.funnel import build_funnel
from figures.known_truth import build_known_truth
from figures.pairing_comparison import build_pairing_comparison
from figures.pairing_strength import build_pairing_strength
from figures.query import MissingRelationError, open_warehouse, study_data_note
from figures.render import DEFAULT_PNG_SCALE, save_chart
from figures.run_forest import build_run_forest
from figures.scenario_viewer import DEFAULT_N_VIEWS, build_scenario_viewers
from figures.style import with_title_note
from figures.temperature_sweep import build_temperature_sweep

# name -> builder(con) -> (chart, data); the paper's Figs. 1-4 in its order (pairing comparison,
# run forest, funnel, pairing strength), then the temperature sweep and the known-truth figure (issue 13),
# which are no figures of the paper
SINGLE_FIGURES: dict[str, Callable[[duckdb.DuckDBPyConnection], tuple[Any, Any]]] = {
    "pairing_comparison": build_pairing_comparison,
    "run_forest": build_run_forest,
    "funnel": build_funnel,
    "pairing_strength": build_pairing_strength,
    "temperature_sweep": build_temperature_sweep,
    "known_truth": build_known_truth,
}
VIEWER_PREFIX = "scenario_viewer"


@dataclass(frozen=True)
class FigureSet:
    """Written figures (name -> format -> path) and the ones not drawn, with the reason."""

    written: dict[str, dict[str, Path]]
    skipped: dict[str, str] = field(default_factory=dict)


def write_figures(
    con: duckdb.DuckDBPyConnection,
    out_dir: Path,
    n_views: int = DEFAULT_N_VIEWS,
    scale: float = DEFAULT_PNG_SCALE,
) -> FigureSet:
    """Draw every figure; one whose data the warehouse lacks is skipped with its reason, not fatal."""
    written: dict[str, dict[str, Path]] = {}
    skipped: dict[str, str] = {}
    note = study_data_note(con)  # '(synthetic world)' ends every title of a synthetic study
    for name, build in SINGLE_FIGURES.items():
        try:
            chart, _ = build(con)
        except (MissingRelationError, ValueError) as exc:
            skipped[name] = str(exc)
            warnings.warn(f"figure {name} not drawn: {exc}", stacklevel=2)
            continue
        written[name] = save_chart(with_title_note(chart, note), out_dir, name, scale)
    try:
        viewers = build_scenario_viewers(con, n_views)
    except (MissingRelationError, ValueError) as exc:
        viewers, skipped[VIEWER_PREFIX] = [], str(exc)
    if not viewers and VIEWER_PREFIX not in skipped:
        skipped[VIEWER_PREFIX] = (
            "no offline selection changed at the base setting: no decision change to view"
        )
    for k, (chart, _) in enumerate(viewers, start=1):
        name = f"{VIEWER_PREFIX}_{k}"
        written[name] = save_chart(with_title_note(chart, note), out_dir, name, scale)
    return FigureSet(written=written, skipped=skipped)


def build_all_figures(
    db_path: str | Path, out_dir: str | Path, n_views: int = DEFAULT_N_VIEWS
) -> dict[str, Path]:
    """Write every figure as HTML, PNG, SVG (and its spec) under `out_dir`; name -> HTML path.

    The PNG, SVG and `.vl.json` of a figure lie beside its HTML with the same stem.
    """
    out = Path(out_dir)
    with open_warehouse(db_path) as con:
        figures = write_figures(con, out, n_views)
    return {name: paths["html"] for name, paths in figures.written.items()}
