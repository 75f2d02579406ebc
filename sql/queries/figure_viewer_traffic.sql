-- Traffic of one decision change as points: every actor's recorded future (`recorded_traffic_paths`)
-- and, for each arm's selected candidate, the reactive future of the actors that answered it
-- differently (`reactive_traffic_paths` keeps only deviating actors; the others follow their
-- recorded future). Only points whose box exists are stored.
with paths as (
    select 'recorded' as traffic, track_id, xy_m
    from recorded_traffic_paths
    where scenario_id = $scenario_id
    union all
    select 'reactive_joint' as traffic, track_id, xy_m
    from reactive_traffic_paths
    where scenario_id = $scenario_id and candidate_id = $joint_candidate_id
    union all
    select 'reactive_control' as traffic, track_id, xy_m
    from reactive_traffic_paths
    where scenario_id = $scenario_id and candidate_id = $control_candidate_id
),
final as (
    select p.traffic, p.track_id, k - 1 as point_index, p.xy_m[2 * k - 1] as x_m, p.xy_m[2 * k] as y_m
    from paths p, range(1, len(p.xy_m) // 2 + 1) r(k)
)
select * from final
order by traffic, track_id, point_index
