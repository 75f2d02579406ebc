"""The coupling sweep (`pairing validate`): worlds of known AV-traffic dependence, oracle and learned runs.

For each coupling of `COUPLINGS` the synthetic world is written from the same scene seeds (same maps,
same marginal behaviour; only how the traffic's choices depend on the AV's differs), the learned
forecasters are trained on it as in `pairing demo`, and the learned runs and the oracle
(`ingest.oracle_forecasts`: the world's own simulator continued from t = 49) are evaluated on it, each
world into its own warehouse under `<work_dir>/worlds/<tag>/` (resumable like the demo: every step
skips what is done). The worlds are then combined into one warehouse (`--db`, default
`<work_dir>/results.duckdb`), rebuilt whole each time: world w's runs and scenarios are named
`<tag>/<run_id>` and `<tag>/<scenario_id>` (tag e.g. 'c0.5'), so the views work across worlds and
`run_forecasters` (forecaster kind, world coupling) splits them; `world_differences` holds, per scene,
how far the recorded futures of two worlds differ.

The combined warehouse holds no input digests, so `pairing evaluate` refuses to write into it; the
per-world warehouses are the resumable records.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import duckdb
import numpy as np
import pyarrow as pa

from ingest.config import SYNTHETIC_ROOT, StudyConfig
from ingest.driver import evaluate_sources
from ingest.forecast_sources import ForecastSource, TrainedModels
from ingest.oracle_forecasts import DEFAULT_DRAWS, ORACLE_RUN_ID, OracleSource
from ingest.study_data import load_study_data
from pairing.study import train_runs
from records.frame import AVFrame
from records.scenario import Scenario
from scenarios.synth.world import write_synthetic_world
from warehouse.catalogue import DIMENSIONS, OPERATIONS, TABLES
from warehouse.connection import check_warehouse, connect
from warehouse.marts import refresh_runs
from warehouse.writers import transaction, write_dimension

COUPLINGS = (0.0, 0.5, 1.0)
PROFILE = "known_truth"  # junction conflicts undecided at t = 49 (scenarios.synth.scene.PROFILES)
DIFFERENCE_THRESHOLD_M = 1.0  # "worlds differ": some track more than this apart within 6 s
# Bookkeeping of the per-world evaluations stays there; failures are results and are combined.
_NOT_COMBINED = frozenset(OPERATIONS) - {"failures"}


def world_tag(coupling: float) -> str:
    """The world's name in run and scenario ids of the combined warehouse, e.g. 'c0.5'."""
    return f"c{coupling:g}"


def world_config(config: StudyConfig, coupling: float) -> StudyConfig:
    """The study of one world: its own work dir, the synthetic world at `coupling`."""
    data = replace(config.data, av2_root=SYNTHETIC_ROOT, synth_coupling=coupling)
    return replace(config, work_dir=config.work_dir / "worlds" / world_tag(coupling), data=data)


@dataclass(frozen=True)
class World:
    """One evaluated world: its coupling, warehouse and evaluation scenarios."""

    coupling: float
    db_path: Path
    evaluation: dict[str, Scenario]


def evaluate_world(
    config: StudyConfig, coupling: float, n_draws: int = DEFAULT_DRAWS, profile: str = PROFILE
) -> tuple[World, int]:
    """Write, train and evaluate one world (each step skipping what is done); returns it and its failures."""
    cfg = world_config(config, coupling)
    root = cfg.data_root
    print(f"world {world_tag(coupling)}: coupling {coupling:g}, profile {profile}, {root}", flush=True)
    write_synthetic_world(
        root,
        n_train=cfg.data.synth_train,
        n_val=cfg.data.synth_val,
        seed=cfg.data.synth_seed,
        coupling=coupling,
        workers=cfg.evaluate.workers,
        profile=profile,
    )
    data = load_study_data(cfg, root)
    train_runs(cfg, data)
    sources: list[ForecastSource] = [TrainedModels(cfg, run) for run in cfg.run_ids]
    sources.append(OracleSource(root, ORACLE_RUN_ID, n_draws, seed=0, workers=cfg.evaluate.workers))
    n_failed = evaluate_sources(cfg, sources, data, cfg.db_path)
    evaluation = {sid: data.scenarios[sid] for sid in data.plan.evaluation_ids}
    return World(coupling, cfg.db_path, evaluation), n_failed


def _city_future(sc: Scenario) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    frame = AVFrame(np.asarray(sc.av_origin_city_m, dtype=np.float64), float(sc.av_heading_city_rad))
    xy = frame.points_to_city(sc.future_xy_m)
    return {track: (xy[k], sc.future_valid[k]) for k, track in enumerate(sc.track_ids)}


def scene_difference_m(a: Scenario, b: Scenario) -> tuple[float, float]:
    """(largest, AV's) distance between two worlds' recorded futures of one scene, city frame.

    Over the tracks both record (the AV and traffic actors with the same track id) and the future
    steps both record; 0 where they share none.
    """
    fa, fb = _city_future(a), _city_future(b)
    worst, av = 0.0, 0.0
    for track in fa.keys() & fb.keys():
        (xa, va), (xb, vb) = fa[track], fb[track]
        both = va & vb
        if both.any():
            d = float(np.hypot(*(xa[both] - xb[both]).T).max())
            worst = max(worst, d)
            if track == a.track_ids[0]:
                av = d
    return worst, av


def world_difference_rows(worlds: Sequence[World]) -> pa.Table:
    """`world_differences` rows: every pair of worlds (higher coupling first), every shared scene."""
    rows: dict[str, list] = {k: [] for k in ("world_coupling", "reference_coupling", "scene_id")}
    rows |= {"max_difference_m": [], "av_max_difference_m": []}
    for world in worlds:
        for reference in worlds:
            if reference.coupling >= world.coupling:
                continue
            for sid in sorted(world.evaluation.keys() & reference.evaluation.keys()):
                worst, av = scene_difference_m(world.evaluation[sid], reference.evaluation[sid])
                rows["world_coupling"].append(world.coupling)
                rows["reference_coupling"].append(reference.coupling)
                rows["scene_id"].append(sid)
                rows["max_difference_m"].append(worst)
                rows["av_max_difference_m"].append(av)
    return pa.table(
        {
            "world_coupling": pa.array(rows["world_coupling"], pa.float64()),
            "reference_coupling": pa.array(rows["reference_coupling"], pa.float64()),
            "scene_id": pa.array(rows["scene_id"], pa.string()),
            "max_difference_m": pa.array(rows["max_difference_m"], pa.float64()),
            "av_max_difference_m": pa.array(rows["av_max_difference_m"], pa.float64()),
        }
    )


def _select_tagged(table: str, columns: Sequence[str]) -> str:
    out = []
    for col in columns:
        if col in ("run_id", "scenario_id"):
            out.append(f"$tag || '/' || {col} as {col}")
        else:
            out.append(col)
    return f"select {', '.join(out)} from w.{table}"


def combine_worlds(worlds: Sequence[World], db_path: Path, differences: pa.Table) -> None:
    """Rebuild the combined warehouse at `db_path` from the worlds' warehouses (atomically replaced)."""
    db_path = Path(db_path)
    partial = db_path.with_name(f"{db_path.stem}.partial{db_path.suffix}")
    for leftover in (partial, Path(f"{partial}.wal")):
        leftover.unlink(missing_ok=True)
    con = connect(partial)
    try:
        with transaction(con, "combine worlds"):
            for world in worlds:
                con.execute(f"attach '{world.db_path}' as w (read_only)")
                for name, table in TABLES.items():
                    if name in _NOT_COMBINED or name == "world_differences":
                        continue
                    verb = "insert or ignore into" if name in DIMENSIONS else "insert into"
                    tagged = {"run_id", "scenario_id"} & set(table.columns)
                    params = {"tag": world_tag(world.coupling)} if tagged else {}
                    sql = f"{verb} {name} by name {_select_tagged(name, table.columns)}"
                    con.execute(sql, params).fetchall()
                con.execute("detach w")
            write_dimension(con, "world_differences", differences)
        with transaction(con, "combined marts"):  # the facts came in outside the writers
            refresh_runs(con)
    finally:
        con.close()
    os.replace(partial, db_path)


def summary_lines(db_path: Path) -> list[str]:
    """Per world: scenes that differ from the uncoupled world, the oracle's dependence and support."""
    con = duckdb.connect(str(db_path), read_only=True)
    try:
        diff = con.execute(
            "select world_coupling, reference_coupling, count(*), avg((max_difference_m > ?)::double), "
            "avg((av_max_difference_m > ?)::double) from world_differences group by all order by all",
            [DIFFERENCE_THRESHOLD_M, DIFFERENCE_THRESHOLD_M],
        ).fetchall()
        oracle = con.execute(
            "select f.world_coupling, count(*), avg(d.mutual_information_bits), "
            "avg(d.mutual_information_mm_bits), avg(d.recorded_in_support::double) "
            "from oracle_dependence as d join run_forecasters as f using (run_id) group by all order by all"
        ).fetchall()
    finally:
        con.close()
    lines = [
        f"coupling {w:g} vs {r:g}: {share:.1%} of {n} scenes differ by > {DIFFERENCE_THRESHOLD_M:g} m "
        f"(AV alone {av:.1%})"
        for w, r, n, share, av in diff
    ]
    lines += [
        f"oracle at coupling {c:g}: mutual information AV-traffic {mi:.3f} bits (Miller-Madow {mm:.3f}) "
        f"over {n} scenarios; recorded future within support in {sup:.1%}"
        for c, n, mi, mm, sup in oracle
    ]
    return lines


def run_validate(
    config: StudyConfig,
    db_path: Path | None = None,
    couplings: Sequence[float] = COUPLINGS,
    n_draws: int = DEFAULT_DRAWS,
    profile: str = PROFILE,
) -> int:
    """Every world of `couplings` end to end, then the combined warehouse; returns the failed scenarios."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    db_path = Path(db_path or config.db_path)
    check_warehouse(db_path)
    worlds, n_failed = [], 0
    for coupling in couplings:
        world, failed = evaluate_world(config, coupling, n_draws, profile)
        worlds.append(world)
        n_failed += failed
    combine_worlds(worlds, db_path, world_difference_rows(worlds))
    for line in summary_lines(db_path):
        print(line)
    print(f"combined warehouse: {db_path} ({len(worlds)} worlds)")
    return n_failed
