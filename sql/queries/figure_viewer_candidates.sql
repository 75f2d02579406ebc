-- The route's candidate paths (t = 0 then 1 Hz to 6 s) as points, with each arm's selection flagged.
with route_candidates as (
    select c.candidate_id, c.accel_target_mps2, c.lateral_offset_m, p.xy_m
    from candidates c
    join candidate_paths p using (scenario_id, candidate_id)
    where c.scenario_id = $scenario_id and c.route_id = $route_id
),
final as (
    select candidate_id, accel_target_mps2, lateral_offset_m,
           candidate_id = $joint_candidate_id as joint_selected,
           candidate_id = $control_candidate_id as control_selected,
           k - 1 as point_index, xy_m[2 * k - 1] as x_m, xy_m[2 * k] as y_m
    from route_candidates, range(1, len(xy_m) // 2 + 1) r(k)
)
select * from final order by candidate_id, point_index
