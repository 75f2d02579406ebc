"""The oracle forecaster: the synthetic world's own distribution of the future, as a run like any other.

For each scenario the simulator is continued from the state at t = 49 `n_draws` times (the
interaction choices not yet made drawn afresh each time; `scenarios.synth.rollout`) and the
continuations are reduced to six joint scene modes and six modes per agent (`ingest.oracle_modes`).
The run enters through the same driver as trained and external runs (`ingest.driver.evaluate_sources`)
with `run_forecasters.forecaster_kind = 'oracle'`, `runs.source = 'external'` (not trained by this
package), and its dependence statistics in `oracle_dependence`.

The control's fixed pair: none. Learned models keep mode 0, their exact constant-velocity mode, out
of the re-pairing; the oracle has no such mode (its mode 0 is merely the most probable one), and
keeping any mode paired would leave part of the true pairing inside the control. So the control
re-pairs all six modes, q_ij = p_i p_j (`run_controls.fixed_mode` NULL, as `--no-fixed-mode`).

Each scenario's continuations are drawn with a seed derived from the run's seed and the scenario id,
so a forecast depends on nothing else (not on list order, shard or worker count) and reruns are
identical. Scenarios are reduced on a local process pool; only compact results come back.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from multiprocessing import get_all_start_methods, get_context
from pathlib import Path
from typing import Protocol

import numpy as np
import pyarrow as pa

from ingest import arrow_records
from ingest.input_digests import Input, combine, file_digest
from ingest.oracle_modes import Dependence, entropy_bits, reduce_continuations, within_support
from records.arrays import NDArrayBool, NDArrayFloat
from records.choices import ForecasterKind
from records.forecast import JointForecast, MarginalForecast
from records.scenario import CURRENT_STEP, Scenario

ORACLE_RUN_ID = "oracle"
DEFAULT_DRAWS = 256
_SYNTH_DIR = Path(__file__).resolve().parent.parent / "scenarios" / "synth"
_MODES_FILE = Path(__file__).resolve().parent / "oracle_modes.py"


class OracleError(ValueError):
    """The oracle cannot forecast these scenarios (e.g. they are not from the synthetic world)."""


class Rollouts(Protocol):
    """Continuations of a scenario from t = 49: xy (D, N, 60, 2), heading (D, N, 60), valid (D, N, 60)."""

    def free_futures(
        self, scenario: Scenario, n_draws: int, seed: int
    ) -> tuple[NDArrayFloat, NDArrayFloat, NDArrayBool]:
        """D continuations of the AV and the scenario's traffic actors, in the AV frame."""
        ...


def scenario_seed(seed: int, scenario_id: str) -> int:
    """The continuation seed of one scenario: a digest of the run's seed and the scenario id."""
    digest = hashlib.blake2b(f"oracle/{seed}/{scenario_id}".encode(), digest_size=8).digest()
    return int.from_bytes(digest, "little") >> 1


@dataclass(frozen=True)
class OracleForecast:
    """What one scenario's reduction hands back: forecasts, dependence, recorded future in support."""

    joint: JointForecast
    marginal: MarginalForecast
    dependence: Dependence
    recorded_in_support: bool


def oracle_forecast(rollouts: Rollouts, scenario: Scenario, n_draws: int, seed: int) -> OracleForecast:
    """Continue `scenario` `n_draws` times and reduce the continuations (one scenario, one process)."""
    xy, _, valid = rollouts.free_futures(scenario, n_draws, scenario_seed(seed, scenario.scenario_id))
    expected = (n_draws, scenario.n_agents, scenario.future_xy_m.shape[1])
    if np.shape(valid) != expected or np.shape(xy) != (*expected, 2):
        raise OracleError(
            f"scenario {scenario.scenario_id}: continuations have shape {np.shape(xy)}, "
            f"expected {(*expected, 2)}"
        )
    modes = reduce_continuations(xy, valid, scenario.history_xy_m[:, CURRENT_STEP])
    in_support = within_support(modes, scenario.future_xy_m, scenario.future_valid)
    return OracleForecast(modes.joint, modes.marginal, modes.dependence, in_support)


# The pool workers' rollouts (fork-inherited; set just before the pool starts).
_WORKER: dict[str, Rollouts] = {}


def _single_thread_blas() -> None:
    """One BLAS thread in this process: the pool is the parallelism.

    Two forked workers with multi-threaded BLAS measured 20x slower on two busy cores. numpy's
    bundled OpenBLAS reads its thread count at load time, so it is set through its own entry point;
    where that is absent (another BLAS), nothing changes but speed.
    """
    os.environ["OMP_NUM_THREADS"] = "1"
    libs = Path(np.__file__).resolve().parent.parent / "numpy.libs"
    for lib in sorted(libs.glob("libscipy_openblas*.so")):
        try:
            handle = ctypes.CDLL(str(lib))
        except OSError:
            continue
        for name in ("scipy_openblas_set_num_threads64_", "openblas_set_num_threads"):
            setter = getattr(handle, name, None)
            if setter is not None:
                setter(1)
                return


def _forecast_in_worker(args: tuple[Scenario, int, int]) -> OracleForecast:
    scenario, n_draws, seed = args
    return oracle_forecast(_WORKER["rollouts"], scenario, n_draws, seed)


def forecast_many(
    rollouts: Rollouts, scenarios: Sequence[Scenario], n_draws: int, seed: int, workers: int = 1
) -> Iterator[OracleForecast]:
    """Oracle forecasts of `scenarios` in their order, on `workers` forked processes (1: in-process).

    Each scenario's forecast depends on its own seed only (`scenario_seed`), so the worker count
    changes no result.
    """
    if workers <= 1 or len(scenarios) < 2 or "fork" not in get_all_start_methods():
        for sc in scenarios:
            yield oracle_forecast(rollouts, sc, n_draws, seed)
        return
    tasks = [(sc, n_draws, seed) for sc in scenarios]
    _WORKER["rollouts"] = rollouts
    try:
        with ProcessPoolExecutor(
            max_workers=workers, mp_context=get_context("fork"), initializer=_single_thread_blas
        ) as pool:
            chunk = max(1, min(8, len(tasks) // (4 * workers)))
            yield from pool.map(_forecast_in_worker, tasks, chunksize=chunk)
    finally:
        _WORKER.pop("rollouts", None)


def _code_digest() -> str:
    """Digest of the simulator's and the reduction's source: the oracle's forecasts are a function of both."""
    files = sorted(_SYNTH_DIR.glob("*.py")) + [_MODES_FILE]
    return combine(*(f"{p.name}={file_digest(p)}" for p in files))


def _default_rollouts(av2_root: Path) -> Rollouts:
    from scenarios.synth.rollout import SyntheticRollouts, is_synthetic_world

    if not is_synthetic_world(av2_root):
        raise OracleError(
            f"{av2_root}: not a synthetic world written by this package; the oracle continues the "
            "synthetic simulator and cannot forecast other scenarios"
        )
    rollouts: Rollouts = SyntheticRollouts(av2_root)
    return rollouts


@dataclass
class OracleForecaster:
    """A loaded oracle: reduces each scenario once and serves forecasts and dependence rows from memory."""

    source: OracleSource
    rollouts: Rollouts
    done: dict[str, OracleForecast] = field(default_factory=dict)

    def _forecasts(self, scenarios: Sequence[Scenario]) -> list[OracleForecast]:
        todo = [sc for sc in scenarios if sc.scenario_id not in self.done]
        made = forecast_many(self.rollouts, todo, self.source.n_draws, self.source.seed, self.source.workers)
        if self.source.progress and todo:
            from tqdm import tqdm

            made = tqdm(made, total=len(todo), desc=f"{self.source.run_id} continuations", unit="scn")
        for sc, forecast in zip(todo, made, strict=True):
            self.done[sc.scenario_id] = forecast
        return [self.done[sc.scenario_id] for sc in scenarios]

    def joint(self, scenarios: Sequence[Scenario]) -> list[JointForecast]:
        """Six joint scene modes of each scenario, probabilities = shares of the continuations."""
        return [f.joint for f in self._forecasts(scenarios)]

    def marginal(self, scenarios: Sequence[Scenario]) -> list[MarginalForecast]:
        """Six modes per agent from the agent's own continuations (the fallback's marginals)."""
        return [f.marginal for f in self._forecasts(scenarios)]

    def facts(self, scenario_ids: Sequence[str]) -> dict[str, pa.Table]:
        """`oracle_dependence` rows of forecast scenarios among `scenario_ids`."""
        ids = [s for s in scenario_ids if s in self.done]
        if not ids:
            return {}
        rows = [self.done[s] for s in ids]
        dep = [r.dependence for r in rows]
        return {
            "oracle_dependence": pa.table(
                {
                    "run_id": pa.array([self.source.run_id] * len(ids), pa.string()),
                    "scenario_id": pa.array(ids, pa.string()),
                    "n_draws": pa.array([d.n_draws for d in dep], pa.int32()),
                    "n_av_outcomes": pa.array([d.n_av_outcomes for d in dep], pa.int32()),
                    "n_traffic_outcomes": pa.array([d.n_traffic_outcomes for d in dep], pa.int32()),
                    "av_entropy_bits": pa.array([d.av_entropy_bits for d in dep], pa.float64()),
                    "traffic_entropy_bits": pa.array([d.traffic_entropy_bits for d in dep], pa.float64()),
                    "mutual_information_bits": pa.array(
                        [d.mutual_information_bits for d in dep], pa.float64()
                    ),
                    "mutual_information_mm_bits": pa.array(
                        [float(d.mutual_information_mm_bits) for d in dep], pa.float64()
                    ),
                    "joint_entropy_bits": pa.array([entropy_bits(r.joint.probs) for r in rows], pa.float64()),
                    "recorded_in_support": pa.array([r.recorded_in_support for r in rows], pa.bool_()),
                }
            )
        }

    def run_row(self, support_threshold_m: float, config_json: str) -> pa.Table:
        """`runs` row: source 'external' (not trained here), train_size = D, seed = the draw seed."""
        return arrow_records.run_row(
            run_id=self.source.run_id,
            train_size=self.source.n_draws,
            seed=self.source.seed,
            source="external",
            joint_checkpoint=None,
            marginal_checkpoint=None,
            support_threshold_m=support_threshold_m,
            config_json=config_json,
        )


@dataclass(frozen=True)
class OracleSource:
    """The oracle run of a synthetic world at `av2_root`: D continuations per scenario from `seed`.

    `rollouts` defaults to the world's own simulator (`scenarios.synth.rollout.SyntheticRollouts`);
    tests pass draws they control. `workers` processes reduce scenarios side by side.
    """

    av2_root: Path
    run_id: str = ORACLE_RUN_ID
    n_draws: int = DEFAULT_DRAWS
    seed: int = 0
    workers: int = 1
    rollouts: Rollouts | None = None
    progress: bool = True

    def __post_init__(self) -> None:
        if self.n_draws < 1:
            raise ValueError(
                f"the oracle needs at least one continuation per scenario, got n_draws={self.n_draws}"
            )

    @property
    def forecaster_kind(self) -> ForecasterKind:
        """The world's own simulator."""
        return "oracle"

    @property
    def fixed_mode(self) -> None:
        """No fixed pair: the oracle has no constant-velocity mode (see the module docstring)."""
        return None

    def control_row(self) -> pa.Table:
        """`run_controls` row with fixed_mode NULL: the control re-pairs all six modes."""
        return pa.table(
            {"run_id": pa.array([self.run_id], pa.string()), "fixed_mode": pa.array([None], pa.int32())}
        )

    def inputs(self) -> tuple[Input, ...]:
        """Source, draws, seed, the control's pair and the simulator's and reduction's code."""
        return (
            Input("source", "oracle", "the synthetic world's simulator continued from t = 49"),
            Input("draws", str(self.n_draws), "continuations per scenario"),
            Input("seed", str(self.seed), "runs.seed: the continuations' seed"),
            Input("fixed mode", "none", "the control's fixed pair"),
            Input("oracle code", _code_digest(), "scenarios/synth/*.py and ingest/oracle_modes.py"),
        )

    def load(self) -> OracleForecaster:
        """The rollouts of the world (refused for a root that is not a synthetic world)."""
        rollouts = self.rollouts if self.rollouts is not None else _default_rollouts(Path(self.av2_root))
        return OracleForecaster(self, rollouts)
