-- The base setting's scenario regrets under every clearance reading (recorded_outcomes.clearance_reading):
-- the offline selections of both arms come from `route_contrasts` (they do not depend on the
-- reading), each selection's recorded regret is looked up under each reading at the setting's
-- footprint scale and horizon, routes are averaged within a scenario, then control minus joint.
-- Under planner_config's reading (`reported`) the rows equal `scenario_effects`; the other reading is
-- the clearance sensitivity of the sensitivities table (`analysis.clearance`).
-- No order: the rows are scattered by key (`analysis.clearance.load_reading_cells`).
with base as (
    select rc.*
    from mart_route_contrasts as rc
    join settings as s using (setting_id)
    where s.is_base
),

routes as (
    select
        oj.clearance_reading, b.setting_id, b.run_id, b.train_size, b.seed, b.scenario_id, b.stratum,
        b.route_id, oj.regret as regret_joint, oc.regret as regret_control
    from base as b
    join recorded_outcomes as oj
        on oj.scenario_id = b.scenario_id and oj.candidate_id = b.selected_candidate_joint
        and oj.footprint_scale = b.footprint_scale and oj.horizon_s = b.horizon_s
    join recorded_outcomes as oc
        on oc.scenario_id = b.scenario_id and oc.candidate_id = b.selected_candidate_control
        and oc.footprint_scale = b.footprint_scale and oc.horizon_s = b.horizon_s
        and oc.clearance_reading = oj.clearance_reading
),

final as (
    select
        r.clearance_reading, r.clearance_reading = pc.clearance_reading as reported,
        r.setting_id, r.run_id, r.train_size, r.seed, r.scenario_id, r.stratum,
        avg(regret_joint order by route_id) as regret_joint,
        avg(regret_control order by route_id) as regret_control,
        avg(regret_control order by route_id) - avg(regret_joint order by route_id) as regret_diff,
        count(*) as n_routes
    from routes as r
    cross join planner_config as pc
    group by all
)

select * from final
