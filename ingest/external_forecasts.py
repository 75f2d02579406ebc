"""The Parquet contract for bring-your-own forecasts: columns, reading, validation, AV-frame records.

Close to av2's `ChallengeSubmission` layout (see docs/forecast_contract.md): one row per
(scenario_id, world, track_id) with the world's `probability` repeated on its rows and the 6 s future
as two 60-element lists in the CITY frame. The optional marginal file has one row per
(scenario_id, track_id, mode) with per-track probabilities. Every problem raises `ForecastFileError`
naming the file; a file is validated whole before anything is returned, so a rejected file writes
nothing. Rows are handled as columns (numpy / polars), never one Python object per row.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import polars as pl
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from ingest.av2_submission import with_world_column
from records.arrays import NDArrayFloat
from records.forecast import N_MODES, JointForecast, MarginalForecast
from records.frame import AVFrame
from records.scenario import AV_TRACK_ID, N_FUTURE_STEPS, Scenario

PROBABILITY_SUM_TOLERANCE = 1e-6  # same as the warehouse's mode_probs check
# No agent moves 100 km in 6 s: a predicted point this far from the AV at t = 49 is a unit or frame
# error (e.g. coordinates in mm, or not in the city frame), and at 1e12 m float32 paths lose metres.
MAX_DISTANCE_FROM_AV_M = 1e5
WORLD_PROBABILITY_TOLERANCE = 1e-9  # rows of one world must repeat the same probability
JOINT_INDEX = "world"
MARGINAL_INDEX = "mode"
# av2's ChallengeSubmission names, accepted as aliases of predicted_x / predicted_y.
COORDINATE_ALIASES = {"predicted_trajectory_x": "predicted_x", "predicted_trajectory_y": "predicted_y"}
_SHOWN = 5  # ids named in an error message before "and N more"


class ForecastFileError(ValueError):
    """A forecast file that breaks the contract; the message names the file and the problem."""

    def __init__(self, path: Path | str, problem: str) -> None:
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")

    def __reduce__(self) -> tuple[type[ForecastFileError], tuple[Path, str]]:
        return (type(self), (self.path, self.problem))


@dataclass(frozen=True)
class ForecastRows:
    """A forecast file's validated columns; n rows, index = world (joint) or mode (marginal)."""

    path: Path
    scenario_id: np.ndarray  # (n,) object
    index: np.ndarray  # (n,) int64
    track_id: np.ndarray  # (n,) object
    probability: NDArrayFloat  # (n,)
    xy_city_m: NDArrayFloat  # (n, 60, 2) city frame


def _names(values: Sequence[object]) -> str:
    shown = ", ".join(str(v) for v in list(values)[:_SHOWN])
    more = len(values) - _SHOWN
    return shown + (f" and {more} more" if more > 0 else "")


def _coordinates(path: Path, table: pa.Table, column: str) -> NDArrayFloat:
    """(n, 60) float64 from a list column; wrong lengths, nulls and NaNs raise naming the first row."""
    col = table.column(column).combine_chunks()
    if not (
        pa.types.is_list(col.type)
        or pa.types.is_large_list(col.type)
        or pa.types.is_fixed_size_list(col.type)
    ):
        raise ForecastFileError(path, f"column {column} must be a list of numbers, got {col.type}")
    if not (pa.types.is_floating(col.type.value_type) or pa.types.is_integer(col.type.value_type)):
        raise ForecastFileError(path, f"column {column} must hold numbers, got {col.type.value_type}")
    lengths = pc.fill_null(pc.list_value_length(col), -1).to_numpy(zero_copy_only=False)
    bad = np.flatnonzero(lengths != N_FUTURE_STEPS)
    if bad.size:
        row = int(bad[0])
        raise ForecastFileError(
            path,
            f"column {column}: {bad.size} row(s) do not hold {N_FUTURE_STEPS} steps (10 Hz over 6 s); first: "
            f"row {row} (scenario {table.column('scenario_id')[row]}, track {table.column('track_id')[row]}) "
            f"has {lengths[row] if lengths[row] >= 0 else 'null'}",
        )
    values = col.flatten()
    if values.null_count:
        raise ForecastFileError(path, f"column {column}: {values.null_count} null coordinate(s)")
    return values.to_numpy(zero_copy_only=False).astype(np.float64).reshape(-1, N_FUTURE_STEPS)


def read_forecast_rows(path: Path | str, index_column: str) -> ForecastRows:
    """Read and check one file's columns: types, nulls, 60 steps, finite values, no duplicate rows."""
    path = Path(path)
    try:
        table = pq.read_table(path)
    except FileNotFoundError:
        raise ForecastFileError(path, "file not found") from None
    except (OSError, pa.ArrowException) as exc:
        raise ForecastFileError(path, f"not a readable Parquet file ({exc})") from None
    table = with_world_column(table, index_column)  # av2's ChallengeSubmission layout: worlds by rank
    table = table.rename_columns([COORDINATE_ALIASES.get(n, n) for n in table.column_names])
    required = ("scenario_id", index_column, "track_id", "probability", "predicted_x", "predicted_y")
    missing = [c for c in required if c not in table.column_names]
    if missing:
        raise ForecastFileError(
            path, f"missing column(s) {', '.join(missing)} (required: {', '.join(required)})"
        )
    if table.num_rows == 0:
        raise ForecastFileError(path, "the file has no rows")
    for column in required:
        if table.column(column).null_count:
            raise ForecastFileError(
                path, f"column {column} has {table.column(column).null_count} null value(s)"
            )
    kinds = {
        "scenario_id": pa.types.is_string,
        "track_id": pa.types.is_string,
        index_column: pa.types.is_integer,
        "probability": lambda t: pa.types.is_floating(t) or pa.types.is_integer(t),
    }
    for column, ok in kinds.items():
        typ = table.schema.field(column).type
        if not (ok(typ) or (column in ("scenario_id", "track_id") and pa.types.is_large_string(typ))):
            raise ForecastFileError(
                path, f"column {column} has type {typ}, which the contract does not allow"
            )
    xy = np.stack(
        [_coordinates(path, table, "predicted_x"), _coordinates(path, table, "predicted_y")], axis=-1
    )
    probability = table.column("probability").to_numpy().astype(np.float64)
    for name, values in (("probability", probability), ("predicted_x/predicted_y", xy)):
        finite = np.isfinite(values).reshape(len(values), -1).all(axis=1)
        if not finite.all():
            row = int(np.flatnonzero(~finite)[0])
            raise ForecastFileError(
                path,
                f"column {name}: {int((~finite).sum())} row(s) hold NaN or infinity; first: row {row} "
                f"(scenario {table.column('scenario_id')[row]}, track {table.column('track_id')[row]})",
            )
    if np.any(probability < 0):
        raise ForecastFileError(path, f"column probability: {int((probability < 0).sum())} negative value(s)")
    keys = pl.DataFrame(table.select(["scenario_id", index_column, "track_id"]))
    duplicated = keys.filter(keys.is_duplicated())
    if duplicated.height:
        first = duplicated.row(0)
        raise ForecastFileError(
            path,
            f"{duplicated.height} duplicate rows for (scenario_id, {index_column}, track_id); first: {first}",
        )
    return ForecastRows(
        path=path,
        scenario_id=np.asarray(table.column("scenario_id").to_pylist(), dtype=object),
        index=table.column(index_column).to_numpy().astype(np.int64),
        track_id=np.asarray(table.column("track_id").to_pylist(), dtype=object),
        probability=probability,
        xy_city_m=xy,
    )


def check_scenario_ids(
    rows: ForecastRows,
    study_ids: Sequence[str],
    root_ids: Sequence[str],
    what: str = "study",
    ignored_ids: Sequence[str] = (),
) -> None:
    """The file covers exactly `study_ids`: ids outside the AV2 root or the study, or missing ones, raise.

    Rows of `ignored_ids` (scenarios of the root that could not be read, recorded as failures) are
    allowed and not used.
    """
    in_file = set(np.unique(rows.scenario_id).tolist()) - set(ignored_ids)
    root, study = set(root_ids), set(study_ids)
    unknown = sorted(in_file - root)
    if unknown:
        raise ForecastFileError(
            rows.path, f"{len(unknown)} scenario id(s) absent from the AV2 root: {_names(unknown)}"
        )
    outside = sorted(in_file - study)
    if outside:
        raise ForecastFileError(
            rows.path,
            f"{len(outside)} scenario id(s) are in neither the {what}'s evaluation nor its "
            f"support-development set: {_names(outside)}",
        )
    absent = sorted(study - in_file)
    if absent:
        raise ForecastFileError(
            rows.path,
            f"{len(absent)} scenario(s) of the {what}'s evaluation/support-development sets have no "
            f"forecast: {_names(absent)}",
        )


def _gather(rows: ForecastRows, scenarios: Sequence[Scenario], index_name: str) -> dict[str, NDArrayFloat]:
    """Per scenario the (K, N) row numbers of its agents in the scenario's order (AV first).

    Rows of traffic actors the scenario did not select are ignored; a selected agent missing for some
    index raises, naming the agents. K must be N_MODES for every scenario, indices 0..K-1.
    """
    frame = pl.DataFrame(
        {"scenario_id": rows.scenario_id.tolist(), "index": rows.index, "track_id": rows.track_id.tolist(),
         "row": np.arange(len(rows.index))}
    )  # fmt: skip
    counts = frame.group_by("scenario_id").agg(
        pl.col("index").n_unique().alias("k"),
        pl.col("index").min().alias("lo"),
        pl.col("index").max().alias("hi"),
    )
    bad = counts.filter((pl.col("k") != N_MODES) | (pl.col("lo") != 0) | (pl.col("hi") != N_MODES - 1))
    if bad.height:
        sid, k, lo, hi = bad.row(0)
        raise ForecastFileError(
            rows.path,
            f"every scenario must have {index_name}s 0..{N_MODES - 1} (the planner and views assume "
            f"{N_MODES} modes); {bad.height} scenario(s) differ, "
            f"first {sid}: {k} {index_name}(s) in {lo}..{hi}",
        )
    agent_ids, agent_pos, agent_sid = [], [], []
    for sc in scenarios:
        ids = (AV_TRACK_ID, *sc.track_ids[1:])
        agent_sid += [sc.scenario_id] * len(ids)
        agent_ids += list(ids)
        agent_pos += list(range(len(ids)))
    agents = pl.DataFrame({"scenario_id": agent_sid, "track_id": agent_ids, "agent": agent_pos})
    grid = agents.join(pl.DataFrame({"index": np.arange(N_MODES)}), how="cross")
    found = grid.join(frame, on=["scenario_id", "index", "track_id"], how="left")
    missing = found.filter(pl.col("row").is_null())
    if missing.height:
        sid = missing["scenario_id"][0]
        first = missing.filter(pl.col("scenario_id") == sid)
        tracks = first["track_id"].unique(maintain_order=True).to_list()
        what = "the AV track 'AV'" if AV_TRACK_ID in tracks else "selected traffic actor(s)"
        raise ForecastFileError(
            rows.path,
            f"scenario {sid}: {what} missing from the forecast ({index_name}s "
            f"{sorted(set(first['index'].to_list()))}): {_names(tracks)}; "
            f"{missing['scenario_id'].n_unique()} scenario(s) affected",
        )
    found = found.sort(["scenario_id", "index", "agent"])
    out: dict[str, NDArrayFloat] = {}
    order = found["row"].to_numpy()
    n_agents = {sc.scenario_id: sc.n_agents for sc in scenarios}
    start = 0
    for sid in found["scenario_id"].unique(maintain_order=True).to_list():
        size = N_MODES * n_agents[sid]
        out[sid] = order[start : start + size].reshape(N_MODES, n_agents[sid])
        start += size
    return out


def _frame(sc: Scenario) -> AVFrame:
    return AVFrame(np.asarray(sc.av_origin_city_m, dtype=np.float64), float(sc.av_heading_city_rad))


def check_plausible_range(
    rows: ForecastRows,
    sc: Scenario,
    rows_km: np.ndarray,
    index_name: str,
    limit_m: float = MAX_DISTANCE_FROM_AV_M,
) -> None:
    """Raise when a predicted point of scenario `sc` lies farther than `limit_m` from its AV at t = 49.

    `rows_km` are the scenario's (K, N) row numbers (`_gather`); the message names the file, the row,
    the scenario, the track and the index.
    """
    origin = np.asarray(sc.av_origin_city_m, dtype=np.float64)
    xy = rows.xy_city_m[rows_km]  # (K, N, 60, 2)
    with np.errstate(over="ignore", invalid="ignore"):
        distance = np.hypot(xy[..., 0] - origin[0], xy[..., 1] - origin[1]).max(axis=-1)  # (K, N)
    far = ~(distance <= limit_m)
    if far.any():
        k, a = (int(v[0]) for v in np.nonzero(far))
        row = int(rows_km[k, a])
        raise ForecastFileError(
            rows.path,
            f"row {row} (scenario {sc.scenario_id}, track {rows.track_id[row]}, {index_name} {k}): "
            f"a predicted point is {distance[k, a]:.3g} m from the AV, beyond the plausible "
            f"{limit_m:.0e} m (city-frame metres expected); {int(far.sum())} row(s) of this scenario",
        )


def joint_forecasts(rows: ForecastRows, scenarios: Sequence[Scenario]) -> dict[str, JointForecast]:
    """Validated AV-frame joint forecasts by scenario id.

    Built from a joint file's rows (see `read_forecast_rows`).
    """
    index = _gather(rows, scenarios, JOINT_INDEX)
    out = {}
    for sc in scenarios:
        rows_km = index[sc.scenario_id]  # (K, N)
        check_plausible_range(rows, sc, rows_km, JOINT_INDEX)
        p_kn = rows.probability[rows_km]
        spread = np.abs(p_kn - p_kn[:, :1]).max()
        if spread > WORLD_PROBABILITY_TOLERANCE:
            raise ForecastFileError(
                rows.path,
                f"scenario {sc.scenario_id}: a world's rows disagree on its probability (by {spread:.3g})",
            )
        probs = p_kn[:, 0].copy()
        total = probs.sum()
        if abs(total - 1.0) > PROBABILITY_SUM_TOLERANCE:
            raise ForecastFileError(
                rows.path,
                f"scenario {sc.scenario_id}: world probabilities sum to {total:.9f}, not 1 "
                f"(tolerance {PROBABILITY_SUM_TOLERANCE:g})",
            )
        xy = _frame(sc).points_to_av(rows.xy_city_m[rows_km])  # (K, N, 60, 2)
        out[sc.scenario_id] = JointForecast(
            av_xy_m=np.ascontiguousarray(xy[:, 0]), traffic_xy_m=np.ascontiguousarray(xy[:, 1:]), probs=probs
        )
    return out


def marginal_forecasts(rows: ForecastRows, scenarios: Sequence[Scenario]) -> dict[str, MarginalForecast]:
    """Validated AV-frame marginal forecasts by scenario id; each track's mode probabilities sum to 1."""
    index = _gather(rows, scenarios, MARGINAL_INDEX)
    out = {}
    for sc in scenarios:
        rows_km = index[sc.scenario_id]  # (K, N)
        check_plausible_range(rows, sc, rows_km, MARGINAL_INDEX)
        p_kn = rows.probability[rows_km]
        totals = p_kn.sum(axis=0)
        bad = np.flatnonzero(np.abs(totals - 1.0) > PROBABILITY_SUM_TOLERANCE)
        if bad.size:
            track = (AV_TRACK_ID, *sc.track_ids[1:])[bad[0]]
            raise ForecastFileError(
                rows.path,
                f"scenario {sc.scenario_id}: mode probabilities of track {track} sum to "
                f"{totals[bad[0]]:.9f}, not 1 (tolerance {PROBABILITY_SUM_TOLERANCE:g}); "
                f"{bad.size} track(s) affected",
            )
        xy = _frame(sc).points_to_av(rows.xy_city_m[rows_km])  # (K, N, 60, 2)
        out[sc.scenario_id] = MarginalForecast(
            av_xy_m=np.ascontiguousarray(xy[:, 0]),
            av_probs=p_kn[:, 0].copy(),
            traffic_xy_m=np.ascontiguousarray(xy[:, 1:].transpose(1, 0, 2, 3)),
            traffic_probs=np.ascontiguousarray(p_kn[:, 1:].T),
        )
    return out


def marginals_of_joint(joint: JointForecast) -> MarginalForecast:
    """The fallback without a marginal file: actor a's modes are its joint modes m with probability p_m."""
    n_traffic = joint.traffic_xy_m.shape[1]
    return MarginalForecast(
        av_xy_m=joint.av_xy_m,
        av_probs=joint.probs,
        traffic_xy_m=np.ascontiguousarray(np.asarray(joint.traffic_xy_m).transpose(1, 0, 2, 3)),
        traffic_probs=np.tile(np.asarray(joint.probs), (n_traffic, 1)),
    )


@dataclass(frozen=True)
class ExternalForecasts:
    """A validated external run's forecasts by scenario id, AV frame."""

    joint: Mapping[str, JointForecast]
    marginal: Mapping[str, MarginalForecast]
    marginal_source: str  # 'file' or 'joint' (the joint's per-actor marginals)


def load_external_forecasts(
    joint_path: Path | str,
    scenarios: Mapping[str, Scenario],
    study_ids: Sequence[str],
    root_ids: Sequence[str],
    marginal_path: Path | str | None = None,
    ignored_ids: Sequence[str] = (),
) -> ExternalForecasts:
    """Read, validate and convert the joint (and optional marginal) file for `study_ids`.

    Rows of `ignored_ids` (unreadable scenarios of the root) are allowed and not used. Raises
    ForecastFileError.
    """
    wanted = [scenarios[s] for s in study_ids]
    rows = read_forecast_rows(joint_path, JOINT_INDEX)
    check_scenario_ids(rows, study_ids, root_ids, ignored_ids=ignored_ids)
    joint = joint_forecasts(rows, wanted)
    if marginal_path is None:
        return ExternalForecasts(joint, {s: marginals_of_joint(f) for s, f in joint.items()}, "joint")
    mrows = read_forecast_rows(marginal_path, MARGINAL_INDEX)
    check_scenario_ids(mrows, study_ids, root_ids, ignored_ids=ignored_ids)
    return ExternalForecasts(joint, marginal_forecasts(mrows, wanted), "file")
