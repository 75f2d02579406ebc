"""The closed sets of strings the study passes between stages and stores, as `Literal` types.

The values are stored verbatim in the warehouse (`arm`, `forecast`, `split_role`, `source` columns)
and matched by SQL, so they stay plain strings rather than Enum members: the types let mypy catch a
misspelt choice, the tuples give the runtime order (`ARMS[0]` is the joint arm, as in every
`(..., 2, ...)` arm axis) and `parse_choice` turns text from a config file or the command line into
a checked value.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Literal, TypeVar, get_args

Arm = Literal["joint", "control"]
"""The learned joint forecast, or its product-of-marginals control."""

ModelKind = Literal["joint", "marginal"]
"""Which forecaster: a checkpoint, a loss, and the `forecast` column of the forecast metrics."""

SplitRole = Literal["support_dev", "evaluation"]
"""What a scenario of the study split is used for: tuning the support threshold, or the estimands."""

ExecutorKind = Literal["local", "ray"]
"""Where per-shard work runs: a local process pool, or a Ray cluster."""

RunSource = Literal["trained", "external"]
"""Where a run's forecasts came from: the package's own models, or files of another forecaster."""

DataSource = Literal["av2", "synthetic", "external"]
"""Where a run's scenarios came from: the configured AV2 root, the package's synthetic world, or a
folder named on the command line (`--av2-root`), whose provenance the study cannot tell."""

ClearanceReading = Literal["all_steps", "observed_steps"]
"""How the recorded clearance term averages over time: over every step of the horizon (a step
without any recorded actor adds no penalty), or only over the steps with some recorded actor."""

ARMS: tuple[Arm, ...] = get_args(Arm)
MODEL_KINDS: tuple[ModelKind, ...] = get_args(ModelKind)
SPLIT_ROLES: tuple[SplitRole, ...] = get_args(SplitRole)
EXECUTOR_KINDS: tuple[ExecutorKind, ...] = get_args(ExecutorKind)
RUN_SOURCES: tuple[RunSource, ...] = get_args(RunSource)
DATA_SOURCES: tuple[DataSource, ...] = get_args(DataSource)
CLEARANCE_READINGS: tuple[ClearanceReading, ...] = get_args(ClearanceReading)

# How a data source reads in a table caption or figure title (`data_source_note`).
DATA_SOURCE_LABELS: dict[DataSource, str] = {
    "av2": "AV2",
    "synthetic": "synthetic world",
    "external": "external scenario folder",
}

_Choice = TypeVar("_Choice", bound=str)


def data_source_note(sources: Iterable[str | None]) -> str:
    """'(synthetic world)' for a study whose runs read anything but a configured AV2 root, else ''.

    `sources` are the runs' data sources (`run_data_sources.data_source`); None (a run recorded
    before the data source was) is skipped. A mixed study names every source, AV2 first:
    '(AV2 and synthetic world)'.
    """
    known = {s for s in sources if s is not None}
    unknown = sorted(known - set(DATA_SOURCES))
    if unknown:
        raise ValueError(f"unknown data source(s) {unknown}; expected one of {DATA_SOURCES}")
    if not known or known == {"av2"}:
        return ""
    return "(" + " and ".join(DATA_SOURCE_LABELS[s] for s in DATA_SOURCES if s in known) + ")"


def parse_choice(value: str, choices: tuple[_Choice, ...], name: str) -> _Choice:
    """Return the member of `choices` equal to `value`, else raise ValueError naming `name`."""
    for choice in choices:
        if value == choice:
            return choice
    raise ValueError(f"{name} must be one of {choices}, got {value!r}")


OutcomeKind = Literal["recorded", "reactive"]
"""How a candidate's outcome was scored: against the one recorded future, or against traffic rolled
out to answer that candidate (`records.reactive.ReactiveTraffic`)."""

ReactiveRule = Literal["synthetic_world", "idm_log_replay"]
"""Which rules drove the reactive traffic: the synthetic world's own simulation continued from
t = 49 with the AV held to the candidate, or IDM log replay of a real scenario's logged paths."""

OUTCOME_KINDS: tuple[OutcomeKind, ...] = get_args(OutcomeKind)
REACTIVE_RULES: tuple[ReactiveRule, ...] = get_args(ReactiveRule)

ForecasterKind = Literal["learned", "oracle", "external"]
"""What made a run's forecasts: this package's trained models, the synthetic world's own simulator
continued from t = 49 (`ingest.oracle_forecasts`), or files of another forecaster."""

FORECASTER_KINDS: tuple[ForecasterKind, ...] = get_args(ForecasterKind)
