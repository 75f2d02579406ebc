"""Fault injection: `pairing evaluate` killed with SIGKILL anywhere, then rerun, ends in the same warehouse.

The README promises that a killed evaluation leaves whole units of work only and that the same command
run again completes it to tables identical to an uninterrupted run. This suite checks the promise the
way a careful user would, on a tiny two-run study of external forecasts (no training) whose world
holds one unreadable scenario, so a recorded failure is part of the work that is killed. The killed
evaluation is the real CLI in a subprocess, so the kill is a real SIGKILL of a process that holds the
DuckDB file; the rerun is the same argv through `pairing.cli.main` in this process (the same command,
without paying the package's ~3 s of imports again).

- An uninterrupted reference counts its commits (`PAIRING_COUNT_COMMITS`: `warehouse.commit_hook`
  appends one `phase:detail` label per commit) and leaves the reference warehouse after each command.
- Kill points at commits spread over every phase (study design, scenario dimensions, run rows, run
  facts): right after the k-th commit (`PAIRING_KILL_AT_COMMIT`) or inside the k-th unit's
  transaction before it commits (`PAIRING_KILL_BEFORE_COMMIT`); plus seeded random times within the
  work. After each kill the same command runs to the end and every table is compared with the
  reference.
- Two evaluations on one warehouse: while one holds the file the other is refused with a message that
  names the holder's PID and writes nothing; once rerun, the warehouse equals the reference.

The oracle is independent of the package: the rows of every table DuckDB lists (wall-clock columns
left out), sorted and hashed, with the differing rows in the failure message.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import io
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
import traceback
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import duckdb
import numpy as np
import pytest

from ingest.config import load_config, packaged_config
from ingest.external_forecasts import marginals_of_joint
from ingest.forecast_export import joint_forecast_table, marginal_forecast_table, write_forecast_table
from ingest.study_data import load_study_data, prepare_data
from pairing.cli import EXIT_REFUSED, EXIT_SCENARIOS_FAILED, main
from tests.ingest.test_executors import speed_forecast
from tests.support.optional_tables import KNOWN_TRUTH_ONLY
from warehouse.catalogue import TABLES, Role
from warehouse.commit_hook import COUNT_COMMITS, KILL_AT_COMMIT, KILL_BEFORE_COMMIT
from warehouse.marts import MARTS, check_sql

REPO = Path(__file__).resolve().parents[2]
WALL_CLOCK_COLUMNS = frozenset({"completed_at", "recorded_at", "applied_at"})
HOOK_VARIABLES = (COUNT_COMMITS, KILL_AT_COMMIT, KILL_BEFORE_COMMIT)
MAX_COMMIT_KILLS = 11
N_RANDOM_KILLS = 3
RANDOM_SEED = 20261215
UNREADABLE_ID = "0000bad0-0000-4000-8000-000000000000"
PARALLEL_TRIALS = 2  # two trials at a time: the suite's budget is two cores
COMMAND_TIMEOUT_S = 180
_IN_PROCESS = threading.Lock()  # one in-process CLI call at a time (it redirects sys.stdout/stderr)

Digests = dict[str, tuple[int, str]]


# --- the oracle: table contents, independent of the package --------------------------------------------


def table_rows(db: Path) -> dict[str, list[str]]:
    """Every table's rows as reprs (exact for floats; wall-clock columns left out), sorted; read-only."""
    con = duckdb.connect(str(db), read_only=True)
    try:
        names = [r[0] for r in con.execute("select table_name from duckdb_tables() order by 1").fetchall()]
        out = {}
        for name in names:
            cols = [d[0] for d in con.execute(f'select * from "{name}" limit 0').description]
            kept = ", ".join(f'"{c}"' for c in cols if c not in WALL_CLOCK_COLUMNS)
            out[name] = sorted(map(repr, con.execute(f'select {kept} from "{name}"').fetchall()))
        return out
    finally:
        con.close()


def table_digests(db: Path) -> Digests:
    """(row count, sha256 of the sorted rows) per table: independent of row order and storage."""
    return {
        name: (len(rows), hashlib.sha256("\n".join(rows).encode()).hexdigest())
        for name, rows in table_rows(db).items()
    }


def describe_difference(db: Path, reference: Path) -> str:
    """Which tables differ from the reference and how (row counts, first rows only on either side)."""
    got, want = table_rows(db), table_rows(reference)
    lines = []
    for name in sorted(set(got) | set(want)):
        a, b = got.get(name), want.get(name)
        if a == b:
            continue
        if a is None or b is None:
            lines.append(f"  table {name}: {'missing' if a is None else 'not in the reference'}")
            continue
        extra, missing = sorted(set(a) - set(b)), sorted(set(b) - set(a))
        lines.append(
            f"  table {name}: {len(a)} rows, reference {len(b)}; {len(missing)} reference rows missing"
            f"{', first ' + missing[0][:300] if missing else ''}; {len(extra)} rows not in the reference"
            f"{', first ' + extra[0][:300] if extra else ''}"
        )
    return "\n".join(lines)


def mart_differences(db: Path) -> list[str]:
    """Marts whose `warehouse.marts.check_sql` query finds cells unequal to their views (must be none)."""
    con = duckdb.connect(str(db), read_only=True)
    try:
        con.execute("set threads = 1")
        sql = {view: check_sql(view) for view in MARTS}
        return [
            f"{v}: {rows[:2]}"
            for v in MARTS
            if (rows := con.execute(sql[v], {"tolerance": 1e-12}).fetchall())
        ]
    finally:
        con.close()


def replayed_copy(db: Path, into: Path) -> Path:
    """A copy of a killed warehouse (file and write-ahead log), its log replayed.

    Opened once, as the rerun's open does; the original is left exactly as the kill left it.
    """
    into.mkdir(parents=True, exist_ok=True)
    for part in (db, db.with_name(db.name + ".wal")):
        if part.exists():
            shutil.copy(part, into / part.name)
    copy = into / db.name
    duckdb.connect(str(copy)).close()
    return copy


# --- the tiny two-run study and its commands -----------------------------------------------------------


@dataclass(frozen=True)
class Command:
    """One `pairing evaluate` of an external run; the warehouse is passed per call."""

    name: str
    args: tuple[str, ...]

    def cli_args(self, db: Path) -> list[str]:
        return ["evaluate", *self.args, "--db", str(db)]


def _env(**hook: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in HOOK_VARIABLES}
    env.update(TQDM_DISABLE="1", **hook)
    return env


def start(command: Command, db: Path, **hook: str) -> subprocess.Popen:
    """The CLI in a subprocess with the commit-hook variables `hook`, in a process group of its own."""
    return subprocess.Popen(
        [sys.executable, "-m", "pairing.cli", *command.cli_args(db)],
        cwd=REPO,
        env=_env(**hook),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )


def kill(proc: subprocess.Popen) -> None:
    """SIGKILL the process and its group (called before it is reaped, so the id is still ours)."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)


def finish(proc: subprocess.Popen) -> tuple[int, str]:
    """Wait (bounded, killed past the limit); (return code, output tail)."""
    try:
        out, err = proc.communicate(timeout=COMMAND_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        kill(proc)
        out, err = proc.communicate()
        return -1, f"ran past {COMMAND_TIMEOUT_S} s:\n{err[-3000:]}"
    return proc.returncode, f"{out[-1000:]}{err[-3000:]}"


def wait_for_first_commit(proc: subprocess.Popen, count_file: Path) -> float:
    """Poll until the process logged its first commit or ended; seconds waited."""
    begin = time.monotonic()
    while proc.poll() is None and not (count_file.exists() and count_file.stat().st_size):
        if time.monotonic() - begin > COMMAND_TIMEOUT_S:
            break
        time.sleep(0.005)
    return time.monotonic() - begin


def run_in_process(command: Command, db: Path) -> tuple[int, str]:
    """The same command through `pairing.cli.main` here: (exit code, its output)."""
    leaked = [v for v in HOOK_VARIABLES if os.environ.get(v)]
    assert not leaked, f"commit-hook variables {leaked} are set in the test process"
    buffer = io.StringIO()
    with _IN_PROCESS, contextlib.redirect_stdout(buffer), contextlib.redirect_stderr(buffer):
        try:
            rc = main(command.cli_args(db))
        except Exception:  # an uncaught error is a finding: keep its traceback
            buffer.write(traceback.format_exc())
            rc = 1
    return rc, buffer.getvalue()[-4000:]


@dataclass(frozen=True)
class Reference:
    """The uninterrupted study: commit labels, work time and finished warehouse after each command."""

    commands: tuple[Command, ...]
    labels: tuple[tuple[str, ...], ...]  # per command, in commit order
    work_s: tuple[float, ...]  # seconds from its first commit to its last, per command
    exit_codes: tuple[int, ...]  # 0, or EXIT_SCENARIOS_FAILED when a scenario failed
    after: tuple[Path, ...]  # the warehouse after each command
    digests: tuple[Digests, ...]
    scratch: Path

    def before(self, c: int) -> Path | None:
        """The warehouse command c starts from (None: no file yet)."""
        return self.after[c - 1] if c else None


def _tiny_config(root: Path) -> Path:
    text = packaged_config("demo").read_text()
    for key, value in {"synth_train": "4", "synth_val": "18", "n_support_dev": "5", "n_evaluation": "8",
                       "shard_size": "3", "workers": "1"}.items():  # fmt: skip
        text, n = re.subn(rf"(?m)^{key} = .*$", f"{key} = {value}", text)
        assert n == 1, key
    path = root / "tiny.toml"
    path.write_text(text)
    return path


def _add_unreadable_scenario(data_root: Path) -> None:
    """A validation folder whose track file is cut short: a recorded failure in every evaluation."""
    model = sorted((data_root / "val").iterdir())[0]
    folder = data_root / "val" / UNREADABLE_ID
    folder.mkdir()
    track = (model / f"scenario_{model.name}.parquet").read_bytes()
    (folder / f"scenario_{UNREADABLE_ID}.parquet").write_bytes(track[: len(track) // 2])
    shutil.copy(
        model / f"log_map_archive_{model.name}.json", folder / f"log_map_archive_{UNREADABLE_ID}.json"
    )


def _write_forecasts(config_path: Path, work: Path, root: Path) -> tuple[Path, Path, Path]:
    """Run 1: speed forecasts. Run 2: the same paths with reversed mode probabilities, and marginals."""
    config = load_config(config_path, work_dir=work)
    _add_unreadable_scenario(prepare_data(config))
    with pytest.warns(UserWarning, match="cannot be read"):
        data = load_study_data(config, prepare_data(config), need_train=False)
    ids = [*data.plan.support_dev_ids, *data.plan.evaluation_ids]
    scenarios = [data.scenarios[s] for s in ids]
    speed = {s: speed_forecast(data.scenarios[s]) for s in ids}
    flipped = {s: dataclasses.replace(f, probs=np.ascontiguousarray(f.probs[::-1])) for s, f in speed.items()}
    marginal = {s: marginals_of_joint(f) for s, f in flipped.items()}
    return (
        write_forecast_table(joint_forecast_table(scenarios, speed), root / "speed.parquet"),
        write_forecast_table(joint_forecast_table(scenarios, flipped), root / "flipped.parquet"),
        write_forecast_table(marginal_forecast_table(scenarios, marginal), root / "flipped_marginal.parquet"),
    )


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> Reference:
    """The tiny world, two external runs' forecast files, and their uninterrupted evaluation."""
    root = tmp_path_factory.mktemp("fault_injection")
    config, work = _tiny_config(root), root / "work"
    speed, flipped, marginal = _write_forecasts(config, work, root)
    common = ("--config", str(config), "--work-dir", str(work), "--train-size", "1")
    commands = (
        Command("speed", (*common, "--forecasts", str(speed), "--name", "speed")),
        Command(
            "flipped",
            (
                *common,
                "--forecasts",
                str(flipped),
                "--marginal-forecasts",
                str(marginal),
                "--name",
                "flipped",
                "--no-fixed-mode",
            ),
        ),
    )
    db = root / "reference" / "results.duckdb"
    db.parent.mkdir()
    labels, work_s, after, exits = [], [], [], []
    for c, command in enumerate(commands):
        count_file = root / f"commits-{c}.txt"
        proc = start(command, db, **{COUNT_COMMITS: str(count_file)})
        wait_for_first_commit(proc, count_file)
        first = time.time()
        rc, output = finish(proc)
        assert rc in (0, EXIT_SCENARIOS_FAILED), f"reference {command.name} exited {rc}:\n{output}"
        exits.append(rc)
        work_s.append(max(0.1, count_file.stat().st_mtime - first))  # until its last commit
        labels.append(tuple(count_file.read_text().splitlines()) if count_file.exists() else ())
        assert labels[-1], f"reference {command.name} logged no commit in {count_file} ({COUNT_COMMITS})"
        after.append(root / f"after-{c}" / db.name)
        after[-1].parent.mkdir()
        shutil.copy(db, after[-1])
    digests = tuple(table_digests(p) for p in after)
    return Reference(commands, tuple(labels), tuple(work_s), tuple(exits), tuple(after), digests, root)


# --- kill trials ----------------------------------------------------------------------------------------


def phase(label: str) -> str:
    """A commit label's phase: the text before the first ':' (`facts:speed:...` -> `facts`)."""
    return label.split(":", 1)[0]


def phase_groups(labels: Sequence[str]) -> list[list[int]]:
    """1-based commit indices, grouped into runs of consecutive commits of one phase."""
    groups: list[list[int]] = []
    for k, label in enumerate(labels, start=1):
        if groups and phase(labels[groups[-1][-1] - 1]) == phase(label):
            groups[-1].append(k)
        else:
            groups.append([k])
    return groups


@dataclass(frozen=True)
class KillPoint:
    command: int
    k: int  # 1-based commit of that command
    before: bool  # inside the k-th unit's transaction, not after its commit
    label: str


def spread_kill_points(labels: Sequence[Sequence[str]], limit: int) -> list[KillPoint]:
    """At most `limit` kill points over every command and phase.

    In this order of priority: each command's last commit (after it), each phase's first unit (inside
    its transaction), each phase's middle and last commit, then commits spaced evenly over the study.
    """
    ranked: list[tuple[int, int, bool]] = [(c, len(ls), False) for c, ls in enumerate(labels)]
    groups = [(c, g) for c, ls in enumerate(labels) for g in phase_groups(ls)]
    ranked += [(c, g[0], True) for c, g in groups]
    ranked += [(c, g[len(g) // 2], False) for c, g in groups] + [(c, g[-1], False) for c, g in groups]
    flat = [(c, k) for c, ls in enumerate(labels) for k in range(1, len(ls) + 1)]
    ranked += [(*flat[int(i)], False) for i in np.linspace(0, len(flat) - 1, limit).round()]
    chosen: dict[tuple[int, int], bool] = {}
    for c, k, before in ranked:
        if len(chosen) < limit:
            chosen.setdefault((c, k), before)
    return [KillPoint(c, k, chosen[c, k], labels[c][k - 1]) for c, k in sorted(chosen)]


@dataclass
class Trial:
    """One kill and rerun: what was asked, what happened, what is wrong (empty: nothing)."""

    command: int
    what: str
    return_code: int | None = None
    commits_before_kill: int = 0
    complete_before_rerun: bool = False
    problem: str = ""


def run_trial(
    ref: Reference, trial: Trial, scratch: Path, hook: dict[str, str], delay_s: float | None
) -> Trial:
    """Start the command on a copy of the warehouse it starts from, kill it, rerun it, compare."""
    command, want = ref.commands[trial.command], ref.digests[trial.command]
    scratch.mkdir(parents=True)
    db, count_file = scratch / "results.duckdb", scratch / "commits.txt"
    if ref.before(trial.command) is not None:
        shutil.copy(ref.before(trial.command), db)
    proc = start(command, db, **hook, **{COUNT_COMMITS: str(count_file)})
    if delay_s is not None:
        wait_for_first_commit(proc, count_file)
        try:
            proc.wait(timeout=delay_s)
        except subprocess.TimeoutExpired:  # still running (not reaped): kill it
            kill(proc)
    trial.return_code, output = finish(proc)
    trial.commits_before_kill = len(count_file.read_text().splitlines()) if count_file.exists() else 0
    if trial.return_code not in (ref.exit_codes[trial.command], -signal.SIGKILL):
        trial.problem = f"the killed run exited {trial.return_code}:\n{output}"
        return trial
    if db.exists():
        trial.complete_before_rerun = table_digests(replayed_copy(db, scratch / "killed")) == want
    rc, output = run_in_process(command, db)
    if rc != ref.exit_codes[trial.command]:
        trial.problem = f"the rerun exited {rc}, the reference {ref.exit_codes[trial.command]}:\n{output}"
    elif table_digests(db) != want:
        trial.problem = "after the rerun the tables differ:\n" + describe_difference(
            db, ref.after[trial.command]
        )
    elif unequal := mart_differences(db):
        trial.problem = f"after the rerun marts differ from their views: {unequal}"
    return trial


def run_trials(
    ref: Reference, planned: Sequence[tuple[Trial, dict[str, str], float | None]], tag: str
) -> list[Trial]:
    with ThreadPoolExecutor(PARALLEL_TRIALS) as pool:
        futures = [
            pool.submit(run_trial, ref, trial, ref.scratch / f"{tag}-{n}", hook, delay)
            for n, (trial, hook, delay) in enumerate(planned)
        ]
        return [f.result() for f in futures]


def summary(trials: Sequence[Trial]) -> str:
    """One line per trial (shown with `pytest -s`): what was asked and what happened."""
    return "\n".join(
        f"command {t.command + 1}, {t.what}: exit {t.return_code}, {t.commits_before_kill} commits before "
        f"the kill, {'complete' if t.complete_before_rerun else 'incomplete'} before the rerun"
        f"{', PROBLEM' if t.problem else ''}"
        for t in trials
    )


def problems(ref: Reference, trials: Sequence[Trial]) -> str:
    return "\n\n".join(
        f"command {t.command + 1} ({ref.commands[t.command].name}), {t.what}: {t.problem}"
        for t in trials
        if t.problem
    )


def test_the_digest_sees_one_changed_value_and_ignores_row_order(
    reference: Reference, tmp_path: Path
) -> None:
    """The oracle can fail: one value changed by 1e-15 changes its table's digest.

    The same rows rewritten in another order, with other wall-clock times, do not.
    """
    db = tmp_path / "copy.duckdb"
    shutil.copy(reference.after[-1], db)
    con = duckdb.connect(str(db))
    con.execute("create temp table shuffled as select * from mode_probs order by random()")
    con.execute("delete from mode_probs")
    con.execute("insert into mode_probs select * from shuffled")
    con.execute("update ingest_shards set completed_at = completed_at + interval 1 hour")
    con.close()
    assert table_digests(db) == reference.digests[-1]
    con = duckdb.connect(str(db))
    n_changed = con.execute(
        "update mode_probs set p = p + 1e-15 where mode = 1 and run_id = 'speed'"
    ).fetchall()[0][0]
    con.close()
    changed = {t for t, d in table_digests(db).items() if d != reference.digests[-1][t]}
    assert n_changed > 0 and changed == {"mode_probs"}
    n = reference.digests[-1]["mode_probs"][0]
    assert f"table mode_probs: {n} rows, reference {n}; {n_changed} reference rows missing" in (
        describe_difference(db, reference.after[-1])
    )


def test_the_reference_fills_every_table_and_commits_in_every_phase(reference: Reference) -> None:
    digests = reference.digests[-1]
    assert set(TABLES) <= set(digests), sorted(set(TABLES) - set(digests))
    # every dimension and fact gets rows; bookkeeping (failures, the analysis's outputs) may stay empty
    empty = sorted(
        t
        for t, table in TABLES.items()
        if table.role is not Role.OPERATION and t not in KNOWN_TRUTH_ONLY and not digests[t][0]
    )
    assert not empty, f"the reference left tables empty: {empty}"
    con = duckdb.connect(str(reference.after[-1]), read_only=True)
    try:
        failed = con.execute("select distinct scenario_id from failures").fetchall()
    finally:
        con.close()
    assert failed == [(UNREADABLE_ID,)], f"the unreadable scenario is not the one failure: {failed}"
    assert reference.exit_codes[0] == EXIT_SCENARIOS_FAILED, reference.exit_codes
    first, second = ({phase(label) for label in labels} for labels in reference.labels)
    assert {"scenarios", "run", "facts"} <= first, reference.labels[0]
    assert {"run", "facts"} <= second and "scenarios" not in second, reference.labels[1]


def test_sigkill_at_commits_of_every_phase_then_rerun_gives_the_reference_tables(
    reference: Reference,
) -> None:
    points = spread_kill_points(reference.labels, MAX_COMMIT_KILLS)
    every_phase = {(c, phase(label)) for c, labels in enumerate(reference.labels) for label in labels}
    assert {(p.command, phase(p.label)) for p in points} == every_phase
    planned = [
        (
            Trial(
                p.command,
                f"{'inside' if p.before else 'after'} commit "
                f"{p.k}/{len(reference.labels[p.command])} ({p.label})",
            ),
            {KILL_BEFORE_COMMIT if p.before else KILL_AT_COMMIT: str(p.k)},
            None,
        )
        for p in points
    ]
    trials = run_trials(reference, planned, "commit")
    print(summary(trials))
    assert not problems(reference, trials), problems(reference, trials)
    for p, trial in zip(points, trials, strict=True):
        assert trial.return_code == -signal.SIGKILL, f"{trial.what}: exited {trial.return_code}, not killed"
        assert trial.commits_before_kill == p.k - p.before, trial
        if p.k == len(reference.labels[p.command]) and not p.before:
            assert trial.complete_before_rerun, f"{trial.what}: the last commit left an incomplete warehouse"
    assert not all(t.complete_before_rerun for t in trials), "no kill left work for the rerun"


def test_sigkill_at_random_times_then_rerun_gives_the_reference_tables(reference: Reference) -> None:
    """Seeded delays after the killed run's first commit, up to the reference's first-to-last commit time.

    So the kill lands among the commits, mid-transaction included, not in the start-up or the exit.
    """
    rng = random.Random(RANDOM_SEED)
    planned = []
    for n in range(N_RANDOM_KILLS):
        c = n % len(reference.commands)
        delay = rng.uniform(0.0, reference.work_s[c])
        planned.append((Trial(c, f"killed {delay:.2f} s after its first commit"), {}, delay))
    trials = run_trials(reference, planned, "random")
    print(summary(trials))
    assert not problems(reference, trials), problems(reference, trials)
    killed = [t for t in trials if t.return_code == -signal.SIGKILL]
    assert killed, f"every run finished before its random kill: {trials}"


def test_two_evaluations_on_one_warehouse_one_is_refused_and_none_corrupts(
    reference: Reference, tmp_path: Path
) -> None:
    """While one evaluation holds the warehouse, a second is refused, naming the holder's PID.

    The first is stopped after its first commit; the second must write nothing; the first then
    finishes; the refused one, rerun, adds nothing; then run 2 ends in the reference warehouse.
    """
    db, count_file = tmp_path / "results.duckdb", tmp_path / "commits.txt"
    first, second = reference.commands
    holder = start(first, db, **{COUNT_COMMITS: str(count_file)})
    try:
        wait_for_first_commit(holder, count_file)
        os.killpg(holder.pid, signal.SIGSTOP)
        assert holder.poll() is None, "the first evaluation ended before it could be held"
        rc, output = finish(start(first, db))
    finally:
        if holder.returncode is None:  # not reaped: the id is still the holder's
            os.killpg(holder.pid, signal.SIGCONT)
        held_rc, held_output = finish(holder)
    assert rc == EXIT_REFUSED, f"the second evaluation exited {rc} instead of being refused:\n{output}"
    last = output.strip().splitlines()[-1]
    assert last.startswith("pairing: ") and "locked by another process" in last, output
    assert f"PID {holder.pid}" in last, f"the message does not name the holder (PID {holder.pid}): {last}"
    assert held_rc == reference.exit_codes[0], f"the holding evaluation exited {held_rc}:\n{held_output}"
    assert table_digests(db) == reference.digests[0], describe_difference(db, reference.after[0])
    assert run_in_process(first, db)[0] == reference.exit_codes[0]
    assert table_digests(db) == reference.digests[0], describe_difference(db, reference.after[0])
    assert run_in_process(second, db)[0] == reference.exit_codes[1]
    assert table_digests(db) == reference.digests[1], describe_difference(db, reference.after[1])
