-- Expected planner cost of each candidate per arm and setting, re-derived from the ingredients with
-- the warehouse's planner_config weights (W_col, W_clr, W_prog, W_comf):
-- sum_m w_m(c) (W_col overlap_m + W_clr clearance_m) + W_prog progress + W_comf comfort at the
-- setting's footprint scale (pre-fallback), and the offline cost that replaces it on fallback routes
-- (W_col collision_probability + W_clr clearance of the marginal fallback, plus the same plan terms).
with weights as (
    select * from planner_config
),

scene_terms as (
    select
        w.run_id, w.scenario_id, w.route_id, w.candidate_id, w.setting_id,
        sum(w.weight_joint * (pc.collision_weight * t.overlap::double + pc.clearance_weight * t.clearance_cost)
            order by w.mode) as traffic_joint,
        sum(w.weight_control * (pc.collision_weight * t.overlap::double + pc.clearance_weight * t.clearance_cost)
            order by w.mode) as traffic_control
    from candidate_weight_pairs as w
    cross join weights as pc
    join settings as s on s.setting_id = w.setting_id
    join traffic_costs as t
        on t.run_id = w.run_id and t.scenario_id = w.scenario_id and t.candidate_id = w.candidate_id
        and t.mode = w.mode and t.footprint_scale = s.footprint_scale
    group by w.run_id, w.scenario_id, w.route_id, w.candidate_id, w.setting_id
),

arms as (
    select *, 'joint' as arm, traffic_joint as expected_traffic_cost from scene_terms
    union all
    select *, 'control' as arm, traffic_control as expected_traffic_cost from scene_terms
),

final as (
    select
        e.run_id, e.scenario_id, e.route_id, e.candidate_id, e.setting_id, e.arm,
        e.expected_traffic_cost + pc.progress_weight * c.progress_cost + pc.comfort_weight * c.comfort_cost
            as expected_cost,
        case
            when rs.fallback then
                pc.collision_weight * f.collision_probability + pc.clearance_weight * f.clearance_cost
                + pc.progress_weight * c.progress_cost + pc.comfort_weight * c.comfort_cost
            else e.expected_traffic_cost + pc.progress_weight * c.progress_cost + pc.comfort_weight * c.comfort_cost
        end as offline_cost,
        rs.fallback
    from arms as e
    cross join weights as pc
    join settings as s on s.setting_id = e.setting_id
    join candidates as c on c.scenario_id = e.scenario_id and c.candidate_id = e.candidate_id
    join route_support as rs
        on rs.run_id = e.run_id and rs.scenario_id = e.scenario_id and rs.route_id = e.route_id
    left join fallback_costs as f
        on f.run_id = e.run_id and f.scenario_id = e.scenario_id and f.candidate_id = e.candidate_id
        and f.footprint_scale = s.footprint_scale
)

select * from final
