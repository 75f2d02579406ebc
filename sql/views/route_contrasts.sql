-- One row per evaluation route, run and setting: the decision funnel (cost, rank, preselection,
-- offline selection) and each arm's recorded-trajectory outcome of its offline selection, looked up at
-- the setting's footprint scale and outcome horizon (the selection itself is always made at 6 s),
-- under the warehouse's reported clearance reading (planner_config.clearance_reading).
-- The reactive_* columns are the same selections' reactive outcomes (`reactive_outcomes`: each
-- candidate against traffic that answers it), looked up alike; NULL where a scenario has none
-- (ingested before schema version 11), which leaves every other column and row as it was.
with decisions as (
    select
        d.run_id, d.scenario_id, d.route_id, d.setting_id, d.arm,
        d.preselected_candidate_id, d.selected_candidate_id, d.fallback,
        o.regret, o.overlap,
        ro.regret as reactive_regret, ro.overlap as reactive_overlap
    from route_decisions as d
    join settings as s on s.setting_id = d.setting_id
    join recorded_outcomes as o
        on o.scenario_id = d.scenario_id and o.candidate_id = d.selected_candidate_id
        and o.footprint_scale = s.footprint_scale and o.horizon_s = s.horizon_s
    join planner_config as pc on pc.clearance_reading = o.clearance_reading
    left join reactive_outcomes as ro
        on ro.scenario_id = d.scenario_id and ro.candidate_id = d.selected_candidate_id
        and ro.footprint_scale = s.footprint_scale and ro.horizon_s = s.horizon_s
        and ro.clearance_reading = pc.clearance_reading
),

paired as (
    select
        run_id, scenario_id, route_id, setting_id,
        any_value(preselected_candidate_id) filter (where arm = 'joint') as preselected_joint,
        any_value(preselected_candidate_id) filter (where arm = 'control') as preselected_control,
        any_value(selected_candidate_id) filter (where arm = 'joint') as selected_joint,
        any_value(selected_candidate_id) filter (where arm = 'control') as selected_control,
        any_value(fallback) filter (where arm = 'joint') as fallback,
        any_value(regret) filter (where arm = 'joint') as regret_joint,
        any_value(regret) filter (where arm = 'control') as regret_control,
        any_value(overlap) filter (where arm = 'joint') as overlap_joint,
        any_value(overlap) filter (where arm = 'control') as overlap_control,
        any_value(reactive_regret) filter (where arm = 'joint') as reactive_regret_joint,
        any_value(reactive_regret) filter (where arm = 'control') as reactive_regret_control,
        any_value(reactive_overlap) filter (where arm = 'joint') as reactive_overlap_joint,
        any_value(reactive_overlap) filter (where arm = 'control') as reactive_overlap_control,
        count(*) as n_arms
    from decisions
    group by run_id, scenario_id, route_id, setting_id
),

final as (
    select
        p.run_id, r.train_size, r.seed, p.scenario_id, sc.stratum, p.route_id, p.setting_id,
        s.tau_m, s.coupling_lambda, s.footprint_scale, s.horizon_s, s.kind,
        rc.cost_changed, rc.rank_changed,
        p.preselected_joint <> p.preselected_control as preselection_changed,
        p.selected_joint <> p.selected_control as selection_changed,
        p.fallback,
        p.regret_joint, p.regret_control, p.overlap_joint, p.overlap_control,
        p.selected_joint as selected_candidate_joint,
        p.selected_control as selected_candidate_control,
        p.reactive_regret_joint, p.reactive_regret_control,
        p.reactive_overlap_joint, p.reactive_overlap_control
    from paired as p
    join route_comparisons as rc
        on rc.run_id = p.run_id and rc.scenario_id = p.scenario_id
        and rc.route_id = p.route_id and rc.setting_id = p.setting_id
    join runs as r on r.run_id = p.run_id
    join scenarios as sc on sc.scenario_id = p.scenario_id
    join settings as s on s.setting_id = p.setting_id
    where sc.split_role = 'evaluation' and p.n_arms = 2
)

select * from final
