"""Parameter counts of both forecasters for a config (`pairing params`); the paper's are the reference."""

from __future__ import annotations

from models.config import TrainConfig
from models.networks import build_predictor, count_parameters

PAPER_PARAMETER_COUNTS = {"joint": 120_894, "marginal": 151_774}


def parameter_counts(config: TrainConfig | None = None) -> dict[str, int]:
    """`{"joint": N, "marginal": M}` trainable parameters of freshly built models."""
    config = config if config is not None else TrainConfig()
    return {kind: count_parameters(build_predictor(kind, config)) for kind in ("joint", "marginal")}


def relative_deviation(counts: dict[str, int]) -> dict[str, float]:
    """Relative difference of each count from the paper's, e.g. 0.01 for 1% more parameters."""
    return {kind: counts[kind] / PAPER_PARAMETER_COUNTS[kind] - 1.0 for kind in PAPER_PARAMETER_COUNTS}
