"""Checkpoint files of one training run: written atomically, read back with `weights_only=True`.

One file holds everything a resume needs (current weights, optimizer and RNG states, early-stopping
counters) and the selected best weights that inference loads.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch

CHECKPOINT_FORMAT = 1
REQUIRED_KEYS = (
    "format",
    "model_kind",
    "seed",
    "config",
    "n_params",
    "epoch",
    "best_epoch",
    "best_val_metric",
    "finished",
    "model_state",
    "best_model_state",
)


def save_checkpoint(payload: dict[str, Any], path: Path) -> None:
    """Write `payload` to a temporary file beside `path`, then rename it over `path`."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp_path = path.with_name(path.name + ".tmp")
    torch.save({"format": CHECKPOINT_FORMAT, **payload}, tmp_path)
    os.replace(tmp_path, path)


def load_checkpoint(path: Path) -> dict[str, Any]:
    """Read a checkpoint written by `save_checkpoint`; ValueError if it is not one."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no checkpoint at {path}")
    payload = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(payload, dict):
        raise ValueError(f"{path} is not a pairing-study checkpoint")
    missing = [key for key in REQUIRED_KEYS if key not in payload]
    if missing:
        raise ValueError(f"checkpoint {path} lacks keys {missing}")
    if payload["format"] != CHECKPOINT_FORMAT:
        raise ValueError(f"checkpoint {path} has format {payload['format']}, expected {CHECKPOINT_FORMAT}")
    return payload
