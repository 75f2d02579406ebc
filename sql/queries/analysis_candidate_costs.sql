-- Per-candidate expected planner costs of both arms on one route at one setting:
-- sum over traffic scenes of w_m(c) (100 collision + 10 clearance) + progress + comfort
-- (weights 100, 10, 1, 1), with the recorded-traffic cost at the setting's footprint and horizon,
-- and which candidate each arm selected offline.
with setting as (
    select setting_id, footprint_scale, horizon_s from settings where setting_id = $setting_id
),
traffic as (
    select
        w.candidate_id,
        w.arm,
        sum(w.weight * (100.0 * t.collision + 10.0 * t.clearance_cost)) as traffic_cost
    from candidate_weights w
    join setting s on w.setting_id = s.setting_id
    join traffic_costs t
        on t.run_id = w.run_id
        and t.scenario_id = w.scenario_id
        and t.candidate_id = w.candidate_id
        and t.mode = w.mode
        and t.footprint_scale = s.footprint_scale
    where w.run_id = $run_id and w.scenario_id = $scenario_id and w.route_id = $route_id
    group by w.candidate_id, w.arm
),
by_arm as (
    select
        candidate_id,
        max(traffic_cost) filter (where arm = 'joint') as traffic_cost_joint,
        max(traffic_cost) filter (where arm = 'control') as traffic_cost_control
    from traffic
    group by candidate_id
),
decisions as (
    select
        max(selected_candidate_id) filter (where arm = 'joint') as selected_joint,
        max(selected_candidate_id) filter (where arm = 'control') as selected_control
    from route_decisions
    where run_id = $run_id and scenario_id = $scenario_id and route_id = $route_id
      and setting_id = $setting_id
),
final as (
    select
        c.candidate_id,
        c.accel_target_mps2,
        c.lateral_offset_m,
        c.progress_m,
        b.traffic_cost_joint + c.progress_cost + c.comfort_cost as cost_joint,
        b.traffic_cost_control + c.progress_cost + c.comfort_cost as cost_control,
        o.cost as recorded_cost,
        o.regret as recorded_regret,
        c.candidate_id = d.selected_joint as selected_joint,
        c.candidate_id = d.selected_control as selected_control
    from candidates c
    join by_arm b using (candidate_id)
    cross join setting s
    cross join decisions d
    join recorded_outcomes o
        on o.scenario_id = c.scenario_id
        and o.candidate_id = c.candidate_id
        and o.footprint_scale = s.footprint_scale
        and o.horizon_s = s.horizon_s
    where c.scenario_id = $scenario_id and c.route_id = $route_id
)
select * from final
order by candidate_id
