"""Where a run's forecasts come from: this package's trained checkpoints, or validated external files.

The evaluation driver (`ingest.driver.evaluate_sources`) runs one algorithm for every run; all that
differs between an own run and an external one sits here: how the forecasts of a list of scenarios
are made, what the run's `runs` row records, and whether the run states its control's fixed pair in
`run_controls` (a run without a row keeps mode 0), and which inputs its records depend on (digested
by `ingest.input_digests`, so a rerun can see that a checkpoint or a forecast file changed), what kind of
forecaster it is (`run_forecasters`), and which fact tables the forecaster itself brings to a
scenario's fact unit besides the planner's (`FORECASTER_FACTS`; the oracle's dependence statistics).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import pyarrow as pa

from ingest import arrow_records
from ingest.config import StudyConfig, parse_run_id
from ingest.external_forecasts import ExternalForecasts
from ingest.input_digests import Input, file_digest
from models.inference import Predictor, load_predictor, predict_joint, predict_marginal
from records.choices import DataSource, ForecasterKind
from records.forecast import CONSTANT_VELOCITY_MODE, JointForecast, MarginalForecast
from records.scenario import Scenario
from scenarios.errors import ScenarioError
from scenarios.synth.rollout import is_synthetic_world, read_manifest

# Run facts a forecaster brings to its scenarios' fact units (not made by the planner's worker).
FORECASTER_FACTS = ("oracle_dependence",)


class Forecaster(Protocol):
    """A run's forecasts, ready to serve: one call per list of scenarios, results in the list's order."""

    def joint(self, scenarios: Sequence[Scenario]) -> list[JointForecast]:
        """Joint forecasts of `scenarios`."""
        ...

    def marginal(self, scenarios: Sequence[Scenario]) -> list[MarginalForecast]:
        """Marginal (fallback) forecasts of `scenarios`."""
        ...

    def run_row(self, support_threshold_m: float, config_json: str) -> pa.Table:
        """The run's one `runs` row."""
        ...

    def facts(self, scenario_ids: Sequence[str]) -> dict[str, pa.Table]:
        """Rows of `FORECASTER_FACTS` for scenarios already forecast (empty for most forecasters)."""
        ...


class ForecastSource(Protocol):
    """One run to evaluate: its id, its control's fixed pair, and how to get its forecasts."""

    @property
    def run_id(self) -> str:
        """The run's id in every warehouse row."""
        ...

    @property
    def fixed_mode(self) -> int | None:
        """The control arm's fixed pair (None: all six modes re-paired)."""
        ...

    @property
    def forecaster_kind(self) -> ForecasterKind:
        """What makes the forecasts (`run_forecasters.forecaster_kind`)."""
        ...

    def control_row(self) -> pa.Table | None:
        """The run's `run_controls` row, or None for a run that keeps the default pair without one."""
        ...

    def load(self) -> Forecaster:
        """Ready the forecasts (e.g. load checkpoints); the driver calls it only for a run with work left."""
        ...

    def inputs(self) -> tuple[Input, ...]:
        """What the run's records depend on besides the scenarios and the planner (files by digest)."""
        ...


@dataclass(frozen=True)
class TrainedModels:
    """A run trained by this package: its joint and marginal checkpoints under the study's work dir."""

    config: StudyConfig
    run_id: str

    def __post_init__(self) -> None:
        parse_run_id(self.run_id)  # a malformed id fails before anything is written

    @property
    def forecaster_kind(self) -> ForecasterKind:
        """This package's trained models."""
        return "learned"

    @property
    def fixed_mode(self) -> int:
        """Trained runs keep the constant-velocity pair, the default that needs no `run_controls` row."""
        return CONSTANT_VELOCITY_MODE

    def control_row(self) -> None:
        """None: the default pair is implied by the absence of a row."""
        return None

    def inputs(self) -> tuple[Input, ...]:
        """Both checkpoints' bytes; the source and the control's pair (training size and seed are the id)."""
        joint = self.config.checkpoint_path(self.run_id, "joint")
        marginal = self.config.checkpoint_path(self.run_id, "marginal")
        return (
            Input("source", "trained", "trained by this package"),
            Input("joint checkpoint", file_digest(joint), str(joint)),
            Input("marginal checkpoint", file_digest(marginal), str(marginal)),
            Input("fixed mode", str(CONSTANT_VELOCITY_MODE), "the control's fixed pair"),
        )

    def load(self) -> LoadedModels:
        """Both predictors in eval mode with their best weights."""
        joint_path = self.config.checkpoint_path(self.run_id, "joint")
        marginal_path = self.config.checkpoint_path(self.run_id, "marginal")
        _, joint_model = load_predictor(joint_path)
        _, marginal_model = load_predictor(marginal_path)
        return LoadedModels(
            self.run_id,
            joint_path,
            marginal_path,
            joint_model,
            marginal_model,
            self.config.evaluate.inference_batch_size,
        )


@dataclass(frozen=True)
class LoadedModels:
    """A trained run's predictors; each call predicts its whole list in batches of `batch_size`.

    Batch composition changes the last bits of a forecast, so callers that must reproduce a run's
    records predict the same lists (see `ingest.driver.evaluate_sources`).
    """

    run_id: str
    joint_path: Path
    marginal_path: Path
    joint_model: Predictor
    marginal_model: Predictor
    batch_size: int

    def joint(self, scenarios: Sequence[Scenario]) -> list[JointForecast]:
        """Joint forecasts of `scenarios`, batched."""
        return predict_joint(self.joint_model, scenarios, batch_size=self.batch_size)

    def marginal(self, scenarios: Sequence[Scenario]) -> list[MarginalForecast]:
        """Marginal forecasts of `scenarios`, batched."""
        return predict_marginal(self.marginal_model, scenarios, batch_size=self.batch_size)

    def facts(self, scenario_ids: Sequence[str]) -> dict[str, pa.Table]:
        """None: trained runs have only the planner's facts."""
        return {}

    def run_row(self, support_threshold_m: float, config_json: str) -> pa.Table:
        """`runs` row: training size and seed from the run id, checkpoints and parameter counts."""
        size, seed = parse_run_id(self.run_id)
        return arrow_records.run_row(
            run_id=self.run_id,
            train_size=size,
            seed=seed,
            source="trained",
            joint_checkpoint=str(self.joint_path),
            marginal_checkpoint=str(self.marginal_path),
            support_threshold_m=support_threshold_m,
            n_params_joint=_n_params(self.joint_model),
            n_params_marginal=_n_params(self.marginal_model),
            config_json=config_json,
        )


@dataclass(frozen=True)
class ForecastFiles:
    """An external run: forecasts read and validated whole from Parquet files (docs/forecast_contract.md).

    `forecasts` holds every study scenario's forecasts (`load_external_forecasts`), so serving a list
    is a look-up; the run records `runs.source = 'external'` and always states its fixed pair.
    """

    run_id: str
    forecasts: ExternalForecasts
    joint_path: Path
    marginal_path: Path | None
    fixed_mode: int | None
    train_size: int
    seed: int

    @property
    def forecaster_kind(self) -> ForecasterKind:
        """Files of another forecaster."""
        return "external"

    def control_row(self) -> pa.Table:
        """`run_controls` row with the run's fixed pair (NULL: every mode re-paired)."""
        return pa.table(
            {
                "run_id": pa.array([self.run_id], pa.string()),
                "fixed_mode": pa.array([self.fixed_mode], pa.int32()),
            }
        )

    def load(self) -> ForecastFiles:
        """The files were read and validated on construction; they serve as they are."""
        return self

    def inputs(self) -> tuple[Input, ...]:
        """The files' bytes, the control's fixed pair and the recorded training size and seed."""
        marginal = (
            Input("marginal forecasts", file_digest(self.marginal_path), str(self.marginal_path))
            if self.marginal_path is not None
            else Input("marginal forecasts", "none", "the joint forecasts' per-actor marginals")
        )
        return (
            Input("source", "external", "forecasts read from files"),
            Input("forecasts", file_digest(self.joint_path), str(self.joint_path)),
            marginal,
            Input(
                "fixed mode",
                "none" if self.fixed_mode is None else str(self.fixed_mode),
                "the control's fixed pair",
            ),
            Input("train size", str(self.train_size), "runs.train_size"),
            Input("seed", str(self.seed), "runs.seed"),
        )

    def joint(self, scenarios: Sequence[Scenario]) -> list[JointForecast]:
        """The file's joint forecasts of `scenarios`."""
        return [self.forecasts.joint[sc.scenario_id] for sc in scenarios]

    def marginal(self, scenarios: Sequence[Scenario]) -> list[MarginalForecast]:
        """The marginal file's forecasts of `scenarios` (or the joint's per-actor marginals)."""
        return [self.forecasts.marginal[sc.scenario_id] for sc in scenarios]

    def facts(self, scenario_ids: Sequence[str]) -> dict[str, pa.Table]:
        """None: external runs have only the planner's facts."""
        return {}

    def run_row(self, support_threshold_m: float, config_json: str) -> pa.Table:
        """`runs` row: the files stand in for the checkpoints; no parameter counts are known."""
        return arrow_records.run_row(
            run_id=self.run_id,
            train_size=self.train_size,
            seed=self.seed,
            source="external",
            joint_checkpoint=str(self.joint_path),
            marginal_checkpoint=str(self.marginal_path) if self.marginal_path else None,
            support_threshold_m=support_threshold_m,
            n_params_joint=None,
            n_params_marginal=None,
            config_json=config_json,
        )


def forecaster_row(
    source: ForecastSource, config: StudyConfig, data_source: DataSource, data_root: Path
) -> pa.Table:
    """The run's `run_forecasters` row: its forecaster kind and its world's coupling.

    The coupling is the one the synthetic world at `data_root` records in its manifest (so a world
    given with `--av2-root` has it too), else `[data].synth_coupling` for the config's own synthetic
    world; NULL for AV2 data and folders that are no synthetic world.
    """
    coupling: float | None = None
    if is_synthetic_world(data_root):
        try:
            coupling = read_manifest(data_root).coupling
        except ScenarioError:
            coupling = None
    if coupling is None and data_source == "synthetic":
        coupling = config.data.synth_coupling
    return pa.table(
        {
            "run_id": pa.array([source.run_id], pa.string()),
            "forecaster_kind": pa.array([source.forecaster_kind], pa.string()),
            "world_coupling": pa.array([coupling], pa.float64()),
        }
    )


def _n_params(model: Predictor) -> int:
    return int(sum(p.numel() for p in model.parameters()))
