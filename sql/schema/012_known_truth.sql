-- Known truth (issue 13): what made each run's forecasts and in which world it was evaluated, how much
-- AV-traffic dependence the oracle's joint holds, and how far worlds of other couplings differ.
-- * `run_forecasters`: the forecaster kind ('learned', 'oracle', 'external') and the synthetic world's
--   coupling (NULL for real data or a folder whose world is unknown), written by the driver with the
--   `runs` row. A table of its own, as `run_controls` (004) and `run_data_sources` (008): DuckDB cannot
--   add a column with a CHECK, and writers of `runs` keep their columns. No row = evaluated before
--   schema version 12.
-- * `oracle_dependence`: per oracle run and evaluation scenario, the mutual information between the
--   AV's outcome and the traffic's outcome over the oracle's D continuations (`ingest.oracle_modes`),
--   and whether the recorded future lies within the oracle's support; written in the scenario's fact
--   unit.
-- * `world_differences`: per evaluation scene and pair of worlds generated from the same scene seeds,
--   the largest displacement between their recorded futures (`pairing validate` writes it into the
--   combined warehouse, where world w's scenario ids read '<world tag>/<scene_id>').

create table run_forecasters (
    run_id varchar primary key references runs (run_id),
    forecaster_kind varchar not null check (forecaster_kind in ('learned', 'oracle', 'external')),
    world_coupling double check (world_coupling >= 0 and world_coupling <= 1)
);
comment on table run_forecasters is 'What made each run''s forecasts and the coupling of the synthetic world it was evaluated in; a run evaluated before schema version 12 has no row.';
comment on column run_forecasters.run_id is 'Run described.';
comment on column run_forecasters.forecaster_kind is '''learned'' (this package''s trained joint and marginal models), ''oracle'' (the synthetic world''s simulator continued from t = 49, reduced to six joint modes) or ''external'' (forecast files of another predictor).';
comment on column run_forecasters.world_coupling is 'Coupling of the synthetic world the run was evaluated in ([data].synth_coupling: 0 = the AV and the traffic decide independently, 1 = the traffic answers the AV); NULL for AV2 data or a folder given with --av2-root.';

create table oracle_dependence (
    run_id varchar not null references runs (run_id),
    scenario_id varchar not null references scenarios (scenario_id),
    n_draws integer not null check (n_draws > 0),
    n_av_outcomes integer not null check (n_av_outcomes between 1 and 6),
    n_traffic_outcomes integer not null check (n_traffic_outcomes between 1 and 6),
    av_entropy_bits double not null check (av_entropy_bits >= 0),
    traffic_entropy_bits double not null check (traffic_entropy_bits >= 0),
    mutual_information_bits double not null check (mutual_information_bits >= 0),
    mutual_information_mm_bits double not null,
    joint_entropy_bits double not null check (joint_entropy_bits >= 0),
    recorded_in_support boolean not null,
    primary key (run_id, scenario_id)
);
comment on table oracle_dependence is 'Dependence between the AV''s and the traffic''s outcome in an oracle run''s continuations of one evaluation scenario (ingest.oracle_modes).';
comment on column oracle_dependence.run_id is 'Oracle run (run_forecasters.forecaster_kind = ''oracle'').';
comment on column oracle_dependence.scenario_id is 'Evaluation scenario continued.';
comment on column oracle_dependence.n_draws is 'Continuations D the forecast and the statistics are made from.';
comment on column oracle_dependence.n_av_outcomes is 'Non-empty clusters of the AV''s own continuations (k-medoids, k = 6): the AV marginal''s modes with probability > 0.';
comment on column oracle_dependence.n_traffic_outcomes is 'Non-empty clusters of the traffic scene''s continuations (k-medoids, k = 6, on the traffic half of the joint distance).';
comment on column oracle_dependence.av_entropy_bits is 'Entropy (bits) of the AV outcome label over the D continuations.';
comment on column oracle_dependence.traffic_entropy_bits is 'Entropy (bits) of the traffic outcome label over the D continuations.';
comment on column oracle_dependence.mutual_information_bits is 'Plug-in mutual information (bits) between the AV and the traffic outcome labels (their D-draw contingency table); 0 when they are independent in the draws, biased upward by about (cells - 1) / (2 D ln 2) otherwise.';
comment on column oracle_dependence.mutual_information_mm_bits is 'Mutual information with the Miller-Madow bias correction of each entropy: plug-in minus (K_joint - K_av - K_traffic + 1) / (2 D ln 2), K the non-empty cells; may be slightly negative.';
comment on column oracle_dependence.joint_entropy_bits is 'Entropy (bits) of the six joint scene-mode probabilities (mode_probs of the run and scenario).';
comment on column oracle_dependence.recorded_in_support is 'True when the recorded future lies within some joint mode''s cluster radius (distance to its medoid at most its farthest member''s, over the recorded (actor, step) pairs).';

create table world_differences (
    world_coupling double not null check (world_coupling >= 0 and world_coupling <= 1),
    reference_coupling double not null check (reference_coupling >= 0 and reference_coupling <= 1),
    scene_id varchar not null,
    max_difference_m double not null check (max_difference_m >= 0),
    av_max_difference_m double not null check (av_max_difference_m >= 0),
    primary key (world_coupling, reference_coupling, scene_id)
);
comment on table world_differences is 'How far two worlds generated from the same scene seeds at different couplings differ, per evaluation scene (pairing validate); study-level, as it spans worlds.';
comment on column world_differences.world_coupling is 'Coupling of the world compared.';
comment on column world_differences.reference_coupling is 'Coupling of the world it is compared with (lower than world_coupling).';
comment on column world_differences.scene_id is 'Scenario id within each world (the combined warehouse names the world''s scenario ''<world tag>/<scene_id>'').';
comment on column world_differences.max_difference_m is 'Largest distance (m) between the two worlds'' recorded positions of the same track (the AV or a traffic actor with the same track id in both) at a future step recorded in both, over the 6 s, in the city frame.';
comment on column world_differences.av_max_difference_m is 'The same for the AV alone.';
