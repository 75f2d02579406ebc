"""TrainConfig: defaults are the paper's, TOML tables load, unknown keys and bad values are refused."""

import tomllib
from pathlib import Path

import pytest

from models.config import TrainConfig, check_model_kind

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


def test_defaults_are_the_papers_protocol():
    config = TrainConfig()
    assert (config.learning_rate, config.batch_size, config.max_epochs) == (3e-4, 8, 50)
    assert (config.d_model, config.n_heads, config.n_layers) == (64, 4, 2)
    assert config.soft_target_temperature_m == 1.0 and config.num_threads == 1


@pytest.mark.parametrize("name", ["paper.toml", "demo.toml"])
def test_shipped_configs_load(name):
    with open(CONFIGS / name, "rb") as handle:
        config = TrainConfig.from_dict(tomllib.load(handle)["train"])
    assert config.batch_size == 8


def test_paper_toml_equals_the_defaults():
    with open(CONFIGS / "paper.toml", "rb") as handle:
        assert TrainConfig.from_dict(tomllib.load(handle)["train"]) == TrainConfig()


def test_demo_toml_is_small():
    """The demo keeps the paper's architecture but trains for minutes, not the paper's 50 epochs."""
    with open(CONFIGS / "demo.toml", "rb") as handle:
        demo = TrainConfig.from_dict(tomllib.load(handle)["train"])
    with open(CONFIGS / "paper.toml", "rb") as handle:
        paper = TrainConfig.from_dict(tomllib.load(handle)["train"])
    assert demo.max_epochs <= 20 < paper.max_epochs
    assert demo.early_stopping_patience < demo.max_epochs
    assert (demo.d_model, demo.n_heads, demo.n_layers) == (paper.d_model, paper.n_heads, paper.n_layers)


def test_unknown_key_is_named():
    with pytest.raises(ValueError, match="learnig_rate"):
        TrainConfig.from_dict({"learnig_rate": 1e-3})


@pytest.mark.parametrize(
    "values",
    [{"batch_size": 0}, {"learning_rate": -1.0}, {"d_model": 66}, {"max_epochs": 0}, {"weight_decay": -0.1}],
    ids=["batch", "lr", "heads-divide", "epochs", "decay"],
)
def test_bad_values_raise(values):
    with pytest.raises(ValueError):
        TrainConfig.from_dict(values)


def test_round_trip_through_dict():
    config = TrainConfig(max_epochs=7, d_model=32)
    assert TrainConfig.from_dict(config.to_dict()) == config


def test_model_kind_check():
    assert check_model_kind("joint") == "joint"
    with pytest.raises(ValueError, match="banana"):
        check_model_kind("banana")
