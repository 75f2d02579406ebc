"""Parameter counts land within 5% of the paper's 120,894 (joint) and 151,774 (marginal)."""

from models.config import TrainConfig
from models.params import PAPER_PARAMETER_COUNTS, parameter_counts, relative_deviation


def test_counts_within_five_percent_of_paper():
    counts = parameter_counts(TrainConfig())
    assert set(counts) == {"joint", "marginal"}
    deviation = relative_deviation(counts)
    assert all(abs(d) <= 0.05 for d in deviation.values()), (counts, PAPER_PARAMETER_COUNTS)


def test_marginal_is_larger_than_joint():
    counts = parameter_counts()
    assert counts["marginal"] > counts["joint"]


def test_counts_follow_the_config():
    assert parameter_counts(TrainConfig(d_model=32, n_heads=4))["joint"] < parameter_counts()["joint"]
