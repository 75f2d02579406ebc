"""The whole study end to end on a tiny synthetic world: every step, then a rerun that adds nothing.

This is the one test that trains real (tiny) models, so it runs one epoch on a few dozen scenes.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import duckdb
import pytest

from ingest.config import load_config, packaged_config
from pairing.cli import main
from tests.support.optional_tables import KNOWN_TRUTH_ONLY
from warehouse.catalogue import RUN_FACTS, TABLES

pytestmark = pytest.mark.slow

# Every table the study must fill (a trained run has no `run_controls` row; a clean study no failure).
COUNTED_TABLES = tuple(t for t in TABLES if t not in ("run_controls", "failures", *KNOWN_TRUTH_ONLY))


def tiny_config_text() -> str:
    """The demo config shrunk: two sizes x two seeds, one epoch, 200 bootstrap replicates."""
    text = packaged_config("demo").read_text()
    for key, value in {
        "synth_train": "36",
        "synth_val": "44",
        "train_sizes": "[12, 24]",
        "n_checkpoint_val": "6",
        "n_support_dev": "8",
        "n_evaluation": "24",
        "seeds": "[17, 29]",
        "max_epochs": "1",
        "replicates": "200",
        "shard_size": "8",
    }.items():
        text, n = re.subn(rf"(?m)^{key} = .*$", f"{key} = {value}", text)
        assert n == 1, key
    return text


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("study")
    config_path = root / "tiny.toml"
    config_path.write_text(tiny_config_text())
    assert main(["run", "--config", str(config_path), "--work-dir", str(root / "work")]) == 0
    return config_path


def _counts(db: Path) -> dict[str, int]:
    con = duckdb.connect(str(db), read_only=True)
    try:
        return {t: con.execute(f"select count(*) from {t}").fetchall()[0][0] for t in COUNTED_TABLES}
    finally:
        con.close()


def test_every_stage_wrote_its_records(study: Path) -> None:
    work = study.parent / "work"
    counts = _counts(work / "results.duckdb")
    assert counts["runs"] == 4
    assert all(n > 0 for n in counts.values()), counts
    con = duckdb.connect(str(work / "results.duckdb"), read_only=True)
    try:
        roles = dict(con.execute("select split_role, count(*) from scenarios group by 1").fetchall())
        assert roles.get("evaluation", 0) > 0 and roles.get("support_dev", 0) > 0
        assert con.execute("select count(*) from route_contrasts").fetchall()[0][0] > 0
        thresholds = con.execute("select support_threshold_m from runs").fetchall()
        assert all(t[0] > 0 for t in thresholds)
        shared = con.execute((Path(__file__).parents[2] / "sql/queries/check_shared_support.sql").read_text())
        assert shared.fetchall() == []
        assert con.execute("select count(*) from intervals").fetchall()[0][0] > 0
    finally:
        con.close()
    assert list((work / "tables").glob("*.csv")), "no tables written"
    assert (work / "figures" / "report.html").is_file() or list((work / "figures").glob("*.png"))
    assert (work / "splits.json").is_file()


def test_rerun_adds_nothing(study: Path) -> None:
    work = study.parent / "work"
    before = _counts(work / "results.duckdb")
    assert main(["evaluate", "--config", str(study), "--work-dir", str(work)]) == 0
    assert _counts(work / "results.duckdb") == before


def test_resume_after_losing_shards_gives_identical_tables(study: Path, tmp_path: Path) -> None:
    """A warehouse that lost a run's later shards (as a killed ingest leaves it) is completed exactly."""
    work = study.parent / "work"
    copy = tmp_path / "results.duckdb"
    shutil.copy(work / "results.duckdb", copy)
    con = duckdb.connect(str(copy))
    run = con.execute("select min(run_id) from runs").fetchall()[0][0]
    shard = con.execute("select max(shard_id) from ingest_shards where run_id = ?", [run]).fetchall()[0][0]
    scenario_ids = [
        r[0]
        for r in con.execute(
            "select distinct scenario_id from mode_probs where run_id = ? order by scenario_id", [run]
        ).fetchall()
    ]
    n_shard = con.execute(
        "select n_scenarios from ingest_shards where run_id = ? and shard_id = ?", [run, shard]
    ).fetchall()[0][0]
    assert n_shard > 0
    con.close()
    # Drop the whole run's facts, units and shard log (what kills before their commits leave); the
    # driver must rebuild them identically from the recorded run row.
    con = duckdb.connect(str(copy))
    for table in (*RUN_FACTS, "ingest_units", "ingest_shards"):
        con.execute(f"delete from {table} where run_id = ?", [run]).fetchall()
    con.close()
    config = load_config(study, work_dir=work)
    from ingest.driver import evaluate_runs

    evaluate_runs(config, db_path=copy, run_ids=[run])
    assert _counts(copy) == _counts(work / "results.duckdb")
    original = duckdb.connect(str(work / "results.duckdb"), read_only=True)
    rebuilt = duckdb.connect(str(copy), read_only=True)
    query = (
        "select scenario_id, route_id, setting_id, arm, selected_candidate_id, selected_cost "
        "from route_decisions where run_id = ? order by all"
    )
    try:
        assert original.execute(query, [run]).fetchall() == rebuilt.execute(query, [run]).fetchall()
        assert len(scenario_ids) > 0
    finally:
        original.close()
        rebuilt.close()


def test_a_synthetic_study_says_so_in_every_caption_and_title(study: Path) -> None:
    """The demo config asks for the synthetic world on purpose: runs, captions and titles record it."""
    import json

    work = study.parent / "work"
    con = duckdb.connect(str(work / "results.duckdb"), read_only=True)
    try:
        sources = con.execute("select data_source, count(*) from run_data_sources group by 1").fetchall()
    finally:
        con.close()
    assert sources == [("synthetic", 4)]
    for md in (work / "tables").glob("*.md"):
        assert "(synthetic world)" in md.read_text().splitlines()[0], md.name
    specs = list((work / "figures").glob("*.vl.json"))
    assert specs
    for spec in specs:
        title = json.loads(spec.read_text())["title"]
        text = title["text"] if isinstance(title, dict) else title
        assert (text[-1] if isinstance(text, list) else text).endswith("(synthetic world)"), spec.name
    assert "(synthetic world)" in (work / "figures" / "report.html").read_text().split("</title>")[0]


def test_evaluating_another_root_leaves_the_studys_split_plan_alone(study: Path, tmp_path: Path) -> None:
    """`evaluate --av2-root` writes its own plan beside its warehouse, not over `<work_dir>/splits.json`."""
    work = study.parent / "work"
    before = (work / "splits.json").read_bytes()
    db = tmp_path / "other.duckdb"
    argv = ["evaluate", "--config", str(study), "--work-dir", str(work), "--av2-root", str(work / "data"),
            "--run", "n12-s17", "--db", str(db)]  # fmt: skip
    assert main(argv) == 0
    assert (work / "splits.json").read_bytes() == before
    assert (tmp_path / "other.splits.json").is_file()
    con = duckdb.connect(str(db), read_only=True)
    try:
        assert con.execute("select run_id from runs").fetchall() == [("n12-s17",)]
    finally:
        con.close()


def test_the_study_stores_world_rule_reactive_outcomes_and_reports_them(study: Path) -> None:
    """Issue 15: every candidate of the synthetic study has reactive outcomes, and the report shows them."""
    from tests.support.reactive_checks import assert_reactive_outcomes_complete

    work = study.parent / "work"
    assert_reactive_outcomes_complete(work / "results.duckdb", "synthetic_world")
    assert {"reactive_aggregate", "reactive_run_effects", "reactive_agreement"} <= {
        p.stem for p in (work / "tables").glob("*.csv")
    }
    report = (work / "figures" / "report.html").read_text()
    assert all(f'id="table-{name}"' in report for name in ("reactive_aggregate", "reactive_agreement"))
