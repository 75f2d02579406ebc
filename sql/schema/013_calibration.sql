-- Calibration of the intervals (issue 13), written by `python -m analysis.calibration`: with one run
-- evaluated on a large pool of scenarios (the oracle at coupling 1), each headline estimand's value on
-- the whole pool is the population value; repeated studies of a given size drawn from the pool, each
-- analysed with the study's own bootstrap (`analysis.estimands.ratio_intervals`), give the empirical
-- coverage of the 95% intervals and their power to exclude zero. An analysis output, like `intervals`
-- (cleared when a run's facts are replaced: `warehouse.catalogue.ANALYSIS_OUTPUTS`).

create table interval_calibration (
    run_id varchar not null,
    estimand varchar not null,
    setting_id varchar not null references settings (setting_id),
    method varchar not null check (method in ('fixed_run', 'stratified')),
    n_scenarios integer not null check (n_scenarios >= 1),
    sampling varchar not null check (sampling in ('with_replacement', 'without_replacement')),
    pool_size integer not null check (pool_size >= 1),
    population_value double,
    n_studies integer not null check (n_studies >= 1),
    n_valid integer not null check (n_valid >= 0),
    coverage double check (coverage between 0 and 1),
    coverage_mc_se double check (coverage_mc_se >= 0),
    power double check (power between 0 and 1),
    mean_estimate double,
    mean_half_width double,
    replicates integer not null check (replicates >= 1),
    seed bigint not null,
    primary key (run_id, estimand, setting_id, method, n_scenarios, sampling)
);
comment on table interval_calibration is 'Empirical coverage and power of the 95% bootstrap intervals over repeated studies drawn from one run''s pool of evaluation scenarios (analysis.calibration).';
comment on column interval_calibration.run_id is 'Run whose evaluated scenarios form the pool (the oracle at coupling 1).';
comment on column interval_calibration.estimand is 'regret_diff (control minus joint, scenario mean) or selection_change_rate (route-weighted), as in intervals.';
comment on column interval_calibration.setting_id is 'Setting of the estimand (the base setting and the temperature sweep).';
comment on column interval_calibration.method is 'fixed_run (scenario bootstrap) or stratified (scenarios resampled within their strata), analysis.estimands.';
comment on column interval_calibration.n_scenarios is 'Scenarios per simulated study.';
comment on column interval_calibration.sampling is 'How a study draws its scenarios from the pool: with_replacement (the pool is the population: independent draws, which the bootstrap assumes) or without_replacement (possible below the pool size; the bootstrap makes no finite-population correction, so coverage runs above nominal by about the factor sqrt(1 - n / N) on the half-width).';
comment on column interval_calibration.pool_size is 'Evaluation scenarios in the pool.';
comment on column interval_calibration.population_value is 'The estimand on the whole pool: the value every study''s interval should cover.';
comment on column interval_calibration.n_studies is 'Simulated studies of this size.';
comment on column interval_calibration.n_valid is 'Studies whose interval was defined (finite ends; e.g. a study without routes has no selection-change rate).';
comment on column interval_calibration.coverage is 'Share of the valid studies whose 95% interval contains population_value.';
comment on column interval_calibration.coverage_mc_se is 'Monte Carlo standard error of coverage, sqrt(c (1 - c) / n_valid).';
comment on column interval_calibration.power is 'Share of the valid studies whose 95% interval excludes zero (the type I error rate when population_value is 0).';
comment on column interval_calibration.mean_estimate is 'Mean point estimate over the valid studies.';
comment on column interval_calibration.mean_half_width is 'Mean of (hi - lo) / 2 over the valid studies.';
comment on column interval_calibration.replicates is 'Bootstrap replicates B of each study''s intervals.';
comment on column interval_calibration.seed is 'Seed of the study draws (each study''s bootstrap seed is drawn from it).';
