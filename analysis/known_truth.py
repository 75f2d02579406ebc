"""The known-truth table: what each forecaster finds in worlds whose AV-traffic dependence we set.

Runs are grouped by the coupling of the synthetic world they were evaluated in and their forecaster
kind (`run_forecasters`). Every group is analysed on its own runs and the scenarios they evaluated
(worlds of a combined warehouse have disjoint scenario ids), with the study's own machinery: the
funnel counts of `analysis.funnel`, the concentration means of `analysis.concentration`, and the
fixed-run, crossed and stratum-preserving bootstrap intervals of `analysis.estimands`, drawn per
group from the one bootstrap seed. Beside them, the dependence the world holds: the mean mutual
information of the oracle's joint at that coupling (`oracle_dependence`) and the share of scenes
whose recorded future moves by more than 1 m against the lowest coupling (`world_differences`).

Rows are at the base setting (`settings.is_base`), pooled over a group's training sizes held
fixed, and per run (`run_id` set, fixed-run interval). The interval rows go to `intervals` with
the group in the estimand's name, `known_truth.<estimand>@<coupling>/<kind>` (e.g.
`known_truth.regret_diff@1/oracle`), since `intervals` has no coupling or kind column.

Run as `python -m analysis.known_truth --db results.duckdb [--json] [--replicates N] [--no-store]`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import duckdb
import numpy as np
import polars as pl

from analysis.bootstrap import DEFAULT_REPLICATES, DEFAULT_SEED
from analysis.concentration import concentration_rows
from analysis.data import Axes, ConcentrationCells, StudyCells, query
from analysis.effects import selection_change_rows
from analysis.estimands import METHODS, draw_resamples, ratio_intervals
from analysis.funnel import STAGES, funnel_table
from records.arrays import NDArrayInt

SENSITIVE_THRESHOLD_M = 1.0  # issue 13: a scene is coupling-sensitive when some actor moves > 1 m
PREFIX = "known_truth"
NEFF = ("neff_joint", "neff_control")


@dataclass(frozen=True)
class Group:
    """The runs of one world coupling and forecaster kind, as indices on the study's run axis."""

    world_coupling: float
    forecaster_kind: str
    run_idx: NDArrayInt


@dataclass(frozen=True)
class KnownTruthInputs:
    """What the known-truth table reads beside the study cells."""

    groups: tuple[Group, ...]
    dependence: pl.DataFrame  # per world coupling (analysis_known_truth_dependence)
    sensitivity: pl.DataFrame  # per world coupling (analysis_known_truth_sensitivity)


def group_estimand(estimand: str, world_coupling: float, forecaster_kind: str) -> str:
    """The `intervals.estimand` of one group's estimate, e.g. 'known_truth.regret_diff@1/oracle'."""
    return f"{PREFIX}.{estimand}@{world_coupling:g}/{forecaster_kind}"


def load_known_truth(
    con: duckdb.DuckDBPyConnection, axes: Axes, threshold_m: float = SENSITIVE_THRESHOLD_M
) -> KnownTruthInputs:
    """Groups of the analysed runs by (world coupling, forecaster kind), and the world measures."""
    runs = query(con, "analysis_known_truth_runs")
    position = {r: k for k, r in enumerate(axes.run_ids)}
    runs = runs.filter(pl.col("run_id").is_in(list(position)))
    groups = []
    for (coupling, kind), part in runs.group_by("world_coupling", "forecaster_kind", maintain_order=True):
        idx = np.array(sorted(position[r] for r in part["run_id"].to_list()), dtype=np.int64)
        groups.append(Group(float(coupling), str(kind), idx))
    return KnownTruthInputs(
        tuple(groups),
        query(con, "analysis_known_truth_dependence"),
        query(con, "analysis_known_truth_sensitivity", {"threshold_m": threshold_m}),
    )


def base_setting_id(axes: Axes) -> str:
    """The base setting (`settings.is_base`); an error naming the problem when there is none."""
    base = axes.settings.filter(pl.col("is_base").fill_null(False))["setting_id"].to_list()
    if len(base) != 1:
        raise ValueError(
            f"the warehouse's settings have {len(base)} base settings (is_base); need exactly one"
        )
    return str(base[0])


def _sub_axes(axes: Axes, setting_idx: NDArrayInt, run_idx: NDArrayInt, scen_idx: NDArrayInt) -> Axes:
    codes = axes.stratum_code[scen_idx]
    strata = tuple(axes.strata[c] for c in np.unique(codes))
    return Axes(
        settings=axes.settings[setting_idx.tolist()],
        run_ids=tuple(axes.run_ids[r] for r in run_idx),
        train_size=axes.train_size[run_idx],
        seed=axes.seed[run_idx],
        scenario_ids=tuple(axes.scenario_ids[j] for j in scen_idx),
        strata=strata,
        stratum_code=np.searchsorted(np.unique(codes), codes).astype(np.int64),
    )


def subset_cells(
    cells: StudyCells, concentration: ConcentrationCells, setting_ids: tuple[str, ...], run_idx: NDArrayInt
) -> tuple[StudyCells, ConcentrationCells]:
    """The cells of some settings and runs, on the scenarios those runs evaluated (present anywhere)."""
    axes = cells.axes
    t_idx = np.array([axes.setting_index(s) for s in setting_ids], dtype=np.int64)
    scen_idx = np.flatnonzero(cells.present[np.ix_(t_idx, run_idx)].any(axis=(0, 1)))
    if scen_idx.size == 0:
        raise ValueError(f"runs {[axes.run_ids[r] for r in run_idx]} have no cells at {setting_ids}")
    sub = _sub_axes(axes, t_idx, run_idx, scen_idx)
    grid = np.ix_(t_idx, run_idx, scen_idx)

    def take(obj: StudyCells | ConcentrationCells) -> dict[str, object]:
        return {
            name: value[grid]
            for name, value in vars(obj).items()
            if isinstance(value, np.ndarray) and value.ndim == 3
        }

    return replace(cells, axes=sub, **take(cells)), replace(concentration, axes=sub, **take(concentration))  # type: ignore[arg-type]


def _interval_rows(
    cells: StudyCells, concentration: ConcentrationCells, replicates: int, seed: int
) -> pl.DataFrame:
    """Regret and selection-change intervals (every method, pooled too) and the N_eff means of one group."""
    axes = cells.axes
    resamples = draw_resamples(axes, replicates, seed)
    regret = ratio_intervals(
        "regret_diff", cells.regret_diff, cells.present, axes.setting_ids, axes, resamples,
        methods=METHODS, pooled=True,
    )  # fmt: skip
    neff = concentration_rows(concentration, resamples).filter(pl.col("estimand").is_in(NEFF))
    return pl.concat([regret, selection_change_rows(cells, resamples), neff])


def _pick(rows: pl.DataFrame, estimand: str, method: str, run_id: str | None, column: str) -> float | None:
    sub = rows.filter(
        (pl.col("estimand") == estimand)
        & (pl.col("method") == method)
        & (pl.col("run_id").is_null() if run_id is None else pl.col("run_id") == run_id)
        & (pl.col("train_size").is_null() if run_id is None else pl.lit(True))
    )
    return float(sub[column][0]) if sub.height == 1 else None


def _funnel_rates(cells: StudyCells, rows: pl.DataFrame) -> dict[str, float]:
    pooled = funnel_table(cells, rows).filter(pl.col("train_size").is_null())
    return {f"{stage}_rate": float(pooled[f"{stage}_rate"][0]) for stage in STAGES}


def _summary(
    cells: StudyCells, rows: pl.DataFrame, run_id: str | None, present: np.ndarray
) -> dict[str, object]:
    """One table row's estimates: funnel rates, N_eff, the regret contrast and its intervals."""
    out: dict[str, object] = {
        "run_id": run_id,
        "n_runs": 1 if run_id is not None else len(cells.axes.run_ids),
        "n_scenarios": int(present.any(axis=0).sum()),
        **_funnel_rates(cells, rows),
    }
    crossed = "crossed" if run_id is None else "fixed_run"
    out["selection_change_lo"] = _pick(rows, "selection_change_rate", crossed, run_id, "lo")
    out["selection_change_hi"] = _pick(rows, "selection_change_rate", crossed, run_id, "hi")
    for name in NEFF:
        out[name] = _pick(rows, name, crossed, run_id, "estimate")
    out["regret_diff"] = _pick(rows, "regret_diff", crossed, run_id, "estimate")
    if run_id is None:
        for m in ("crossed", "stratified"):
            out[f"{m}_lo"] = _pick(rows, "regret_diff", m, None, "lo")
            out[f"{m}_hi"] = _pick(rows, "regret_diff", m, None, "hi")
    else:
        out["fixed_run_lo"] = _pick(rows, "regret_diff", "fixed_run", run_id, "lo")
        out["fixed_run_hi"] = _pick(rows, "regret_diff", "fixed_run", run_id, "hi")
    return out


def known_truth_analysis(
    inputs: KnownTruthInputs,
    cells: StudyCells,
    concentration: ConcentrationCells,
    replicates: int = DEFAULT_REPLICATES,
    seed: int = DEFAULT_SEED,
    setting_id: str | None = None,
) -> tuple[pl.DataFrame, pl.DataFrame]:
    """The known-truth table and its `intervals` rows (group-named estimands); empty without groups.

    Args:
        inputs: the groups and world measures (`load_known_truth`).
        cells: the study cells of every run.
        concentration: their concentration cells.
        replicates: bootstrap replicates per interval.
        seed: the bootstrap seed (each group's draws start from it).
        setting_id: the setting shown (default the base setting).
    """
    if not inputs.groups:
        return pl.DataFrame(), pl.DataFrame()
    setting = setting_id or base_setting_id(cells.axes)
    table, stored = [], []
    for group in inputs.groups:
        sub, conc = subset_cells(cells, concentration, (setting,), group.run_idx)
        rows = _interval_rows(sub, conc, replicates, seed)
        names = {
            e: group_estimand(e, group.world_coupling, group.forecaster_kind) for e in set(rows["estimand"])
        }
        stored.append(rows.with_columns(pl.col("estimand").replace_strict(names, return_dtype=pl.String)))
        head = {"world_coupling": group.world_coupling, "forecaster_kind": group.forecaster_kind}
        table.append({**head, **_summary(sub, rows, None, sub.present[0])})
        for r, run_id in enumerate(sub.axes.run_ids):
            one, _ = subset_cells(sub, conc, (setting,), np.array([r]))
            runs_rows = rows.filter(pl.col("run_id") == run_id)
            per_run = _summary(
                one, pl.concat([runs_rows, _as_crossed(runs_rows)]), run_id, sub.present[0, [r]]
            )
            table.append({**head, **per_run})
    frame = pl.DataFrame(table, infer_schema_length=None).with_columns(pl.lit(setting).alias("setting_id"))
    frame = frame.join(inputs.dependence, on="world_coupling", how="left").join(
        inputs.sensitivity, on="world_coupling", how="left"
    )
    lead = ["world_coupling", "forecaster_kind", "run_id", "setting_id"]
    frame = frame.select(*lead, pl.exclude(lead)).sort(
        "world_coupling", "forecaster_kind", "run_id", nulls_last=False
    )
    return frame, pl.concat(stored)


def _as_crossed(run_rows: pl.DataFrame) -> pl.DataFrame:
    """A run's fixed-run selection-change rows as the pooled rows `funnel_table` joins (one run)."""
    return run_rows.filter(pl.col("estimand") == "selection_change_rate").with_columns(
        pl.lit("crossed").alias("method"), pl.lit(None, dtype=pl.String).alias("run_id"),
        pl.lit(None, dtype=pl.Int32).alias("train_size"),
    )  # fmt: skip


def main(argv: list[str] | None = None) -> None:
    """CLI: print the known-truth table and write its interval rows to the warehouse."""
    from analysis.cli import emit, parser
    from analysis.data import connect_read_only, load_concentration_cells, load_study_cells
    from analysis.store import write_intervals

    p = parser(
        "Known truth: dependence, funnel, N_eff and regret contrast per world coupling and forecaster."
    )
    p.add_argument("--no-store", action="store_true", help="do not write the interval rows")
    args = p.parse_args(argv)
    con = connect_read_only(args.db)
    try:
        cells = load_study_cells(con)
        concentration = load_concentration_cells(con, cells.axes)
        inputs = load_known_truth(con, cells.axes)
    finally:
        con.close()
    if not inputs.groups:
        raise SystemExit(f"{args.db}: no run has a world coupling in run_forecasters (schema 012)")
    table, rows = known_truth_analysis(inputs, cells, concentration, args.replicates, args.seed)
    if not args.no_store:
        write_intervals(args.db, rows)
    emit(table, args.json)


if __name__ == "__main__":
    main()
