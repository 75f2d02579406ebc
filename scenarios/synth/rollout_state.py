"""The simulator's state at t = 49 of each written val scenario, stored beside the world.

A reactive rollout or a free continuation starts from the simulator's explicit state at t = 49
(`continuation.Snapshot`) plus the world's own future draw, the scene's pose in the city frame, the
AV's path and which simulated agent each recorded track follows. Regenerating all of it from the
manifest (compose the scene, simulate the history, cut the tracks) costs 20-30 ms a scenario; the
world writer has it in hand, so it stores it as `<root>/synth_state/<scenario_id>.npz` (about
90 KB) and rollouts read it back in 1.5-2.5 ms. The file is a plain `.npz` written with fixed
member order and timestamps, so the same world gives byte-identical files. It holds its format
version and the scenario's key (`world.scenario_key`); a file of another version or scenario is
refused, naming it.
"""

from __future__ import annotations

import io
import math
import os
import zipfile
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from records.arrays import NDArrayFloat
from scenarios.errors import ScenarioError
from scenarios.synth import continuation as cont
from scenarios.synth import decisions as dec
from scenarios.synth import dynamics
from scenarios.synth.observation import RecordedTrack
from scenarios.synth.scene import Scene
from scenarios.synth.traffic import PATH_SPACING_M, Tables, padded_paths

STATE_DIR = "synth_state"
STATE_PARTITIONS = ("val",)
"""Partitions whose states are kept: evaluation draws every scenario it rolls out from val
(`ingest.study_data`); a rollout of a training scene regenerates its state."""
STATE_VERSION = 1
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)
_DERIVED = ("paths_m", "normals", "path_end_m")  # rebuilt from the unpadded paths on reading


@dataclass(frozen=True)
class RolloutState:
    """Everything a rollout of one scenario needs from the generator (local frame of the scene)."""

    snapshot: cont.Snapshot
    world_choices: dec.Decisions  # the world's own future draw (batch 1)
    agent_of_track: dict[str, int]  # recorded track id -> simulated agent
    rotation_rad: float  # local -> city frame: rotate, then translate
    translation_m: NDArrayFloat  # (2,)
    av_path_m: NDArrayFloat  # (K, 2) the AV's planned path (its arc length is the simulator's)


def state_of(
    scene: Scene, snapshot: cont.Snapshot, world_choices: dec.Decisions, tracks: list[RecordedTrack]
) -> RolloutState:
    """The rollout state of a generated scenario."""
    return RolloutState(
        snapshot=snapshot,
        world_choices=world_choices,
        agent_of_track={t.track_id: t.agent for t in tracks},
        rotation_rad=float(scene.rotation_rad),
        translation_m=np.asarray(scene.translation_m, dtype=float),
        av_path_m=np.asarray(scene.plans[0].path_m, dtype=float),
    )


def state_path(av2_root: Path, scenario_id: str) -> Path:
    """Where a world keeps one scenario's rollout state."""
    return Path(av2_root) / STATE_DIR / f"{scenario_id}.npz"


def _members(state: RolloutState, key: bytes) -> dict[str, np.ndarray]:
    snap = state.snapshot
    out: dict[str, np.ndarray] = {
        "version": np.array(STATE_VERSION),
        "key": np.frombuffer(key, dtype=np.uint8),
        "history_s_m": snap.history_s_m,
        "history_v_mps": snap.history_v_mps,
        "committed": snap.committed,
        "track_ids": np.array(sorted(state.agent_of_track), dtype=str),
        "rotation_rad": np.array(state.rotation_rad),
        "translation_m": state.translation_m,
        "av_path_m": state.av_path_m,
    }
    out["track_agents"] = np.array([state.agent_of_track[t] for t in out["track_ids"]], dtype=np.int64)
    tables = snap.tables
    for f in fields(Tables):
        if f.name not in _DERIVED:
            out[f"tables.{f.name}"] = np.asarray(getattr(tables, f.name))
    # the paths unpadded (the padding and the normals are rebuilt from them exactly, as build_tables does)
    lengths = np.rint(tables.path_end_m / PATH_SPACING_M).astype(np.int64) + 1
    out["path_points"] = lengths
    out["paths_m"] = np.concatenate([tables.paths_m[i, :k] for i, k in enumerate(lengths)])
    for f in fields(dynamics.State):
        out[f"state.{f.name}"] = getattr(snap.state, f.name)
    for prefix, choices in (
        ("history_decisions", snap.history_decisions),
        ("world_choices", state.world_choices),
    ):
        for f in fields(dec.Decisions):
            out[f"{prefix}.{f.name}"] = getattr(choices, f.name)
    return out


def _pack(members: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """All arrays' bytes in one `blob` member (each at an 8-byte aligned offset) and their `layout`.

    Some 50 small arrays read as two .npy members: each member costs a header parse on reading.
    """
    chunks, layout, offset = [], [], 0
    for name, array in sorted(members.items()):
        data = np.ascontiguousarray(array).tobytes()
        layout.append(f"{name};{np.asarray(array).dtype.str};{','.join(map(str, np.shape(array)))};{offset}")
        pad = -len(data) % 8
        chunks.append(data + bytes(pad))
        offset += len(data) + pad
    return {"blob": np.frombuffer(b"".join(chunks), dtype=np.uint8), "layout": np.array(layout, dtype=str)}


def _unpack(packed: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The arrays of `_pack`, by name."""
    blob = packed["blob"]
    out = {}
    for entry in packed["layout"]:
        name, dtype, shape_text, offset = str(entry).split(";")
        shape = tuple(int(d) for d in shape_text.split(",") if d)
        out[name] = np.frombuffer(blob, dtype=dtype, count=math.prod(shape), offset=int(offset)).reshape(
            shape
        )
    return out


def write_rollout_state(path: Path, state: RolloutState, key: bytes) -> None:
    """Write `state` of the scenario named `key` to `path` atomically, with byte-reproducible content."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with zipfile.ZipFile(tmp, "w") as archive:
        for name, array in sorted(_pack(_members(state, key)).items()):
            buffer = io.BytesIO()
            np.lib.format.write_array(buffer, array, allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            archive.writestr(info, buffer.getvalue())
    tmp.replace(path)


def read_rollout_state(path: Path, key: bytes) -> RolloutState:
    """The state `write_rollout_state` wrote for the scenario named `key`; ScenarioError on any problem."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as archive:
            raw = _unpack({name: archive[name] for name in archive.files})
        if int(raw["version"]) != STATE_VERSION:
            raise ScenarioError(
                path, f"rollout state of format {int(raw['version'])}, this code reads {STATE_VERSION}"
            )
        if raw["key"].tobytes() != key:
            raise ScenarioError(path, "rollout state of another scenario (its key differs)")
        paths, normals, path_end_m = padded_paths(
            np.split(raw["paths_m"], np.cumsum(raw["path_points"])[:-1])
        )
        tables = Tables(
            **{f.name: raw[f"tables.{f.name}"] for f in fields(Tables) if f.name not in (*_DERIVED, "n")},
            n=int(raw["tables.n"]),
            paths_m=paths,
            normals=normals,
            path_end_m=path_end_m,
        )
        snapshot = cont.Snapshot(
            tables=tables,
            state=dynamics.State(**{f.name: raw[f"state.{f.name}"] for f in fields(dynamics.State)}),
            history_s_m=raw["history_s_m"],
            history_v_mps=raw["history_v_mps"],
            history_decisions=_decisions(raw, "history_decisions"),
            committed=raw["committed"],
        )
        return RolloutState(
            snapshot=snapshot,
            world_choices=_decisions(raw, "world_choices"),
            agent_of_track={
                str(t): int(a) for t, a in zip(raw["track_ids"], raw["track_agents"], strict=True)
            },
            rotation_rad=float(raw["rotation_rad"]),
            translation_m=raw["translation_m"],
            av_path_m=raw["av_path_m"],
        )
    except ScenarioError:
        raise
    except (OSError, ValueError, KeyError, TypeError, zipfile.BadZipFile) as exc:
        raise ScenarioError(path, f"unreadable rollout state ({type(exc).__name__}: {exc})") from exc


def _decisions(raw: dict[str, np.ndarray], prefix: str) -> dec.Decisions:
    return dec.Decisions(**{f.name: raw[f"{prefix}.{f.name}"] for f in fields(dec.Decisions)})
