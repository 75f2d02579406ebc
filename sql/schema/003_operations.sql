-- Bookkeeping: ingest shards (atomic units of a run), failures, and the analysis's interval estimates.

create table ingest_shards (
    run_id varchar not null references runs (run_id),
    shard_id varchar not null,
    n_scenarios integer not null check (n_scenarios >= 0),
    completed_at timestamp not null,
    primary key (run_id, shard_id)
);
comment on table ingest_shards is 'Completed ingest shards; a shard''s rows and this row are written in one transaction, so a shard appears whole or not at all.';
comment on column ingest_shards.run_id is 'Run the shard belongs to.';
comment on column ingest_shards.shard_id is 'Shard identifier within the run (stable across re-runs).';
comment on column ingest_shards.n_scenarios is 'Distinct scenarios written by the shard.';
comment on column ingest_shards.completed_at is 'Commit time of the shard.';

create table failures (
    run_id varchar not null,
    scenario_id varchar not null,
    stage varchar not null,
    reason varchar not null,
    recorded_at timestamp not null,
    primary key (run_id, scenario_id, stage)
);
comment on table failures is 'Scenarios that could not be processed, with the reason; the run goes on without them. The first failure per stage is kept.';
comment on column failures.run_id is 'Run during which the failure happened (''*'' when no run is involved, e.g. reading).';
comment on column failures.scenario_id is 'Scenario that failed.';
comment on column failures.stage is 'Pipeline stage that failed, e.g. read, forecast, plan, outcome.';
comment on column failures.reason is 'Error message.';
comment on column failures.recorded_at is 'When the failure was recorded.';

create table intervals (
    estimand varchar not null,
    setting_id varchar references settings (setting_id),
    train_size integer,
    run_id varchar,
    method varchar not null check (method in ('fixed_run', 'crossed', 'stratified', 'seed_t')),
    estimate double,
    lo double,
    hi double,
    replicates integer check (replicates >= 0),
    seed bigint
);
comment on table intervals is 'Interval estimates written by analysis: one row per estimand, setting, pooling level and method.';
comment on column intervals.estimand is 'What is estimated, e.g. regret_diff or selection_change_rate.';
comment on column intervals.setting_id is 'Setting of the estimate.';
comment on column intervals.train_size is 'Training size, NULL when pooled over sizes.';
comment on column intervals.run_id is 'Run of a fixed-run interval, NULL otherwise.';
comment on column intervals.method is 'fixed_run, crossed, stratified or seed_t.';
comment on column intervals.estimate is 'Point estimate.';
comment on column intervals.lo is 'Lower bound of the 95% interval.';
comment on column intervals.hi is 'Upper bound of the 95% interval.';
comment on column intervals.replicates is 'Bootstrap replicates (0 for the t interval).';
comment on column intervals.seed is 'Random seed of the bootstrap.';
