-- Reactive outcomes (issue 15): every candidate scored against traffic that answers it, beside the
-- recorded-trajectory outcomes, and the paths the scenario viewer draws.
-- * `reactive_outcomes`: the `recorded_outcomes` columns, with the same key and meaning, against
--   each candidate's own reactive traffic (`planner.reactive_outcomes`), plus the `rule` that
--   drove the traffic ('synthetic_world': the synthetic world's own simulation continued from
--   t = 49 with the AV held to the candidate; 'idm_log_replay': each logged vehicle keeps its path,
--   its speed set by IDM against its leader and the candidate). A table of its own rather than an
--   `outcome_kind` key on `recorded_outcomes`, so every reader of `recorded_outcomes` keeps its
--   meaning; the views carry the reactive kind in `reactive_*` columns (sql/README.md).
-- * `recorded_traffic_paths`: each traffic actor's recorded future at 2 Hz, for the viewer.
-- * `reactive_traffic_paths`: a candidate's reactive traffic at 2 Hz, only for the actors whose
--   reactive future deviates from the recorded one (sparse: the others equal `recorded_traffic_paths`).
-- All three are forecast-independent scenario dimensions, written in the scenario's unit.

create table reactive_outcomes (
    scenario_id varchar not null,
    candidate_id varchar not null,
    footprint_scale double not null check (footprint_scale > 0),
    horizon_s double not null check (horizon_s > 0),
    clearance_reading varchar not null check (clearance_reading in ('all_steps', 'observed_steps')),
    rule varchar not null check (rule in ('synthetic_world', 'idm_log_replay')),
    overlap boolean not null,
    clearance_cost double not null check (clearance_cost >= 0),
    cost double not null,
    regret double not null check (regret >= 0),
    primary key (scenario_id, candidate_id, footprint_scale, horizon_s, clearance_reading),
    foreign key (scenario_id, candidate_id) references candidates (scenario_id, candidate_id)
);
comment on table reactive_outcomes is 'Each candidate against its own reactive traffic (traffic rolled out to answer that candidate), per footprint scale, horizon and clearance reading; forecast-independent, so shared by every run. The outcome_kind ''reactive'' beside recorded_outcomes (kind ''recorded'').';
comment on column reactive_outcomes.scenario_id is 'Scenario of the candidate.';
comment on column reactive_outcomes.candidate_id is 'Candidate evaluated.';
comment on column reactive_outcomes.footprint_scale is 'Scale of the AV and traffic rectangles.';
comment on column reactive_outcomes.horizon_s is 'Horizon (s) to which the reactive collision and clearance terms are truncated.';
comment on column reactive_outcomes.clearance_reading is 'Over which steps the clearance term is a time mean: ''all_steps'' (every step of the horizon) or ''observed_steps'' (the steps at which some box of this candidate''s reactive traffic exists). Views read planner_config.clearance_reading.';
comment on column reactive_outcomes.rule is 'Rules that drove the traffic: ''synthetic_world'' (the synthetic world''s simulation continued from t = 49 with the AV held to the candidate) or ''idm_log_replay'' (logged paths, IDM speeds reacting to leader and candidate).';
comment on column reactive_outcomes.overlap is 'True when the footprint overlaps a reactive actor box that exists at the same step, within the horizon.';
comment on column reactive_outcomes.clearance_cost is 'Unweighted clearance term against the candidate''s reactive traffic, under the row''s clearance reading.';
comment on column reactive_outcomes.cost is 'Weighted sum of overlap, clearance, full-plan progress and comfort with the planner_config weights.';
comment on column reactive_outcomes.regret is 'Reactive regret: cost minus the lowest reactive cost on the candidate''s route at the same scale, horizon and reading (>= 0).';

create table recorded_traffic_paths (
    scenario_id varchar not null references scenarios (scenario_id),
    track_id varchar not null,
    xy_m float[] not null,
    primary key (scenario_id, track_id)
);
comment on table recorded_traffic_paths is 'Each traffic actor''s recorded future at 2 Hz, for the scenario viewer.';
comment on column recorded_traffic_paths.scenario_id is 'Scenario of the actor.';
comment on column recorded_traffic_paths.track_id is 'AV2 track id of the traffic actor.';
comment on column recorded_traffic_paths.xy_m is 'Flattened points x0, y0, x1, y1, ... in the AV frame (m) at t = 0 (last observed step), 0.5, 1.0, ..., 6 s, only where the actor has a recorded state (a track that starts late or ends early has fewer points).';

create table reactive_traffic_paths (
    scenario_id varchar not null,
    candidate_id varchar not null,
    track_id varchar not null,
    xy_m float[] not null,
    primary key (scenario_id, candidate_id, track_id),
    foreign key (scenario_id, candidate_id) references candidates (scenario_id, candidate_id)
);
comment on table reactive_traffic_paths is 'A candidate''s reactive traffic at 2 Hz, only for actors whose reactive future deviates from the recorded one (more than 0.1 m at some step, or another set of steps with a box); an actor without a row followed its recorded future. For the scenario viewer.';
comment on column reactive_traffic_paths.scenario_id is 'Scenario of the candidate.';
comment on column reactive_traffic_paths.candidate_id is 'Candidate the traffic answered.';
comment on column reactive_traffic_paths.track_id is 'AV2 track id of the traffic actor.';
comment on column reactive_traffic_paths.xy_m is 'Flattened points x0, y0, x1, y1, ... in the AV frame (m) at t = 0, 0.5, ..., 6 s, only where the actor''s box exists (fewer points where it does not).';
