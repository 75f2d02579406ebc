"""The `pairing` command line: each subcommand wires the stages for one job and nothing more."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ingest.config import ConfigError, StudyConfig, load_config, packaged_config
from records.choices import EXECUTOR_KINDS
from scenarios.errors import ScenarioError, StudyDataError
from warehouse.errors import WarehouseError


def _cmd_synth(args: argparse.Namespace) -> int:
    from scenarios.synth.world import write_synthetic_world

    summary = write_synthetic_world(
        Path(args.out),
        n_train=args.train,
        n_val=args.val,
        seed=args.seed,
        coupling=args.coupling,
        workers=args.workers,
    )
    print(summary)
    return 0


def _cmd_inspect(args: argparse.Namespace) -> int:
    from ingest.inspect_scenarios import run_inspect

    return run_inspect(Path(args.path), as_json=args.json, out=sys.stdout)


def _cmd_candidates(args: argparse.Namespace) -> int:
    from ingest.candidate_report import run_candidates
    from planner.config import PlannerConfig

    planner = load_config(args.config).planner if args.config else PlannerConfig()
    return run_candidates(Path(args.root), planner, as_json=args.json, out=sys.stdout)


def _cmd_params(args: argparse.Namespace) -> int:
    from models.params import parameter_counts

    config = load_config(args.config) if args.config else None
    counts = parameter_counts(config.train) if config else parameter_counts()
    if args.json:
        print(json.dumps(counts))
    else:
        for kind, n in counts.items():
            print(f"{kind:<9} {n:>9,d} parameters")
    return 0


def _cmd_train(args: argparse.Namespace) -> int:
    from ingest.executors import make_executor
    from pairing.study import train_runs

    config = load_config(args.config, work_dir=args.work_dir, synthetic=args.synthetic)
    sizes = [args.train_size] if args.train_size else None
    seeds = [args.seed] if args.seed is not None else None
    with make_executor(args.executor, max(1, config.evaluate.workers), args.address) as executor:
        train_runs(config, train_sizes=sizes, seeds=seeds, executor=executor)
    return 0


# Exit codes: 0 done, 2 refused (bad input, changed input, unusable warehouse: nothing or only whole
# units written), 3 done but some scenarios failed (recorded in `failures`; the last line says how many).
EXIT_REFUSED = 2
EXIT_SCENARIOS_FAILED = 3


def _failures_exit(n_failed: int) -> int:
    return EXIT_SCENARIOS_FAILED if n_failed else 0


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from ingest.driver import EXTERNAL_TRAIN_SIZE, evaluate_external, evaluate_runs
    from ingest.executors import make_executor
    from ingest.external_forecasts import ForecastFileError

    config = load_config(args.config, work_dir=args.work_dir, synthetic=args.synthetic)
    db = Path(args.db) if args.db else config.db_path
    av2_root = Path(args.av2_root) if args.av2_root else None
    if av2_root is not None and args.synthetic:
        raise ConfigError("--synthetic and --av2-root name two different data sources; drop one of them")
    external = (args.name, args.marginal_forecasts, args.fixed_mode, args.train_size)
    if args.forecasts is None and any(v is not None for v in external):
        raise ConfigError(
            "--name, --marginal-forecasts, --fixed-mode/--no-fixed-mode and --train-size need --forecasts"
        )
    if args.forecasts is not None and (not args.name or args.run):
        raise ConfigError("--forecasts needs --name NAME (the new run's id) and no --run")
    fixed_mode = None if args.fixed_mode == "none" else int(args.fixed_mode or 0)
    with make_executor(args.executor, max(1, config.evaluate.workers), args.address) as executor:
        if args.forecasts is None:
            n_failed = evaluate_runs(
                config,
                db_path=db,
                run_ids=args.run or None,
                av2_root=av2_root,
                executor=executor,
                replace=args.replace,
            )
            return _failures_exit(n_failed)  # failures are recorded and reported; the run goes on
        try:
            n_failed = evaluate_external(
                config,
                Path(args.forecasts),
                args.name,
                marginal_path=Path(args.marginal_forecasts) if args.marginal_forecasts else None,
                fixed_mode=fixed_mode,
                db_path=db,
                av2_root=av2_root,
                executor=executor,
                train_size=args.train_size or EXTERNAL_TRAIN_SIZE,
                replace=args.replace,
            )
        except WarehouseError:
            raise
        except (ForecastFileError, ValueError) as exc:
            print(f"pairing: {exc}", file=sys.stderr)
            return EXIT_REFUSED
    return _failures_exit(n_failed)


def _cmd_forecasts_export(args: argparse.Namespace) -> int:
    from ingest.forecast_export import export_run_forecasts

    config = load_config(args.config, work_dir=args.work_dir)
    n = export_run_forecasts(
        config, args.run, Path(args.out), Path(args.marginal_out) if args.marginal_out else None
    )
    print(
        f"{n} scenarios of run {args.run} -> {args.out}"
        + (f" and {args.marginal_out}" if args.marginal_out else "")
    )
    return 0


def _run_study_and_report(config: StudyConfig) -> int:
    from pairing.study import run_study

    n_failed = run_study(config)
    if n_failed:  # the evaluation said it too; this is the command's last line
        print(f"{n_failed} scenario(s) failed; see the `failures` table of {config.db_path}")
    return _failures_exit(n_failed)


def _cmd_run(args: argparse.Namespace) -> int:
    return _run_study_and_report(load_config(args.config, work_dir=args.work_dir, synthetic=args.synthetic))


def _cmd_demo(args: argparse.Namespace) -> int:
    return _run_study_and_report(load_config(packaged_config("demo"), work_dir=args.work_dir))


def _cmd_validate(args: argparse.Namespace) -> int:
    from pairing.validate import run_validate

    config = load_config(args.config, work_dir=args.work_dir)
    n_failed = run_validate(config, db_path=Path(args.db) if args.db else None, n_draws=args.draws)
    return _failures_exit(n_failed)


def build_parser() -> argparse.ArgumentParser:
    """All subcommands and their flags."""
    parser = argparse.ArgumentParser(prog="pairing", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("synth", help="write the synthetic world as AV2 files")
    p.add_argument("--out", required=True)
    p.add_argument("--train", type=int, required=True)
    p.add_argument("--val", type=int, required=True)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--coupling", type=float, default=1.0)
    p.add_argument("--workers", type=int, default=2)
    p.set_defaults(func=_cmd_synth)

    p = sub.add_parser("inspect", help="describe a scenario folder or an AV2 split")
    p.add_argument("path")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_cmd_inspect)

    p = sub.add_parser("candidates", help="candidates per scene and how many each planner limit rejected")
    p.add_argument("root", help="a scenario folder or a folder of scenario folders")
    p.add_argument("--config", help="study TOML whose [planner] settings to use (default: the defaults)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_cmd_candidates)

    p = sub.add_parser("params", help="parameter counts of both forecasters")
    p.add_argument("--config")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_cmd_params)

    for name, func, helptext in (
        ("train", _cmd_train, "train the runs of a config"),
        ("evaluate", _cmd_evaluate, "evaluate trained runs into the warehouse"),
        ("run", _cmd_run, "the whole study: data, training, evaluation, tables, figures"),
    ):
        p = sub.add_parser(name, help=helptext)
        p.add_argument("--config", required=True)
        p.add_argument("--work-dir", help="override the config's work_dir")
        p.add_argument(
            "--synthetic",
            action="store_true",
            help='run on the synthetic world on purpose (as [data].av2_root = "synthetic")',
        )
        if name == "train":
            p.add_argument("--train-size", type=int)
            p.add_argument("--seed", type=int)
        if name == "evaluate":
            p.add_argument("--run", action="append", help="run id such as n1000-s17 (repeatable)")
            p.add_argument("--db", help="warehouse path (default: <work_dir>/results.duckdb)")
            p.add_argument("--av2-root", help="evaluate on this AV2-layout folder instead")
            p.add_argument(
                "--forecasts", help="external joint forecasts (Parquet, docs/forecast_contract.md)"
            )
            p.add_argument("--name", help="run id of the external forecasts")
            p.add_argument(
                "--marginal-forecasts", help="external marginal forecasts for the fallback (Parquet)"
            )
            fixed = p.add_mutually_exclusive_group()
            fixed.add_argument(
                "--fixed-mode",
                type=int,
                choices=range(6),
                metavar="K",
                help="mode the control keeps as a fixed pair (default 0)",
            )
            fixed.add_argument(
                "--no-fixed-mode",
                dest="fixed_mode",
                action="store_const",
                const="none",
                help="no fixed pair: the control re-pairs all six modes",
            )
            p.add_argument("--train-size", type=int, help="training size recorded for the external run")
            p.add_argument(
                "--replace",
                action="store_true",
                help="delete the evaluated runs' records (each run in one transaction) and evaluate them "
                "again, e.g. after a checkpoint or forecast file changed",
            )
        if name in ("train", "evaluate"):
            p.add_argument(
                "--executor",
                choices=EXECUTOR_KINDS,
                default="local",
                help="where training jobs / per-shard work run (default: local process pool)",
            )
            p.add_argument("--address", help="Ray cluster address (with --executor ray)")
        p.set_defaults(func=func)

    p = sub.add_parser("forecasts", help="forecast files in the external contract")
    fsub = p.add_subparsers(dest="forecasts_command", required=True)
    e = fsub.add_parser("export", help="write a run's joint (and marginal) forecasts as Parquet")
    e.add_argument("--config", required=True)
    e.add_argument("--work-dir", help="override the config's work_dir")
    e.add_argument("--run", required=True, help="run id such as n1000-s17")
    e.add_argument("--out", required=True, help="joint forecasts file (.parquet)")
    e.add_argument("--marginal-out", help="also write the marginal forecasts here")
    e.set_defaults(func=_cmd_forecasts_export)

    p = sub.add_parser(
        "validate", help="coupling sweep: worlds at coupling 0, 0.5, 1 with oracle and learned runs"
    )
    p.add_argument("--config", required=True, help="study TOML, e.g. configs/known_truth.toml")
    p.add_argument("--work-dir", help="override the config's work_dir")
    p.add_argument("--db", help="combined warehouse (default: <work_dir>/results.duckdb)")
    p.add_argument("--draws", type=int, default=256, help="oracle continuations per scenario (default 256)")
    p.set_defaults(func=_cmd_validate)

    p = sub.add_parser("demo", help="`pairing run` with configs/demo.toml")
    p.add_argument("--work-dir", help="override the demo's work_dir")
    p.set_defaults(func=_cmd_demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `pairing` console script."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ConfigError, StudyDataError, ScenarioError, WarehouseError, FileNotFoundError) as exc:
        print(f"pairing: {exc}", file=sys.stderr)
        return EXIT_REFUSED


if __name__ == "__main__":
    sys.exit(main())
