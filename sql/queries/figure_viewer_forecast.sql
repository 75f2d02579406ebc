-- The joint forecast's paths of one scenario-run as points: the AV's modes with their probability p_m,
-- the traffic actors' modes with each arm's conditioned weight w_m(c) of that arm's selected candidate.
with paths as (
    select mode, track_id, xy_m
    from forecast_paths
    where run_id = $run_id and scenario_id = $scenario_id and forecast = 'joint'
),
probs as (
    select mode, p from mode_probs where run_id = $run_id and scenario_id = $scenario_id
),
weights as (
    select mode,
           max(weight) filter (where arm = 'joint' and candidate_id = $joint_candidate_id) as weight_joint,
           max(weight) filter (where arm = 'control' and candidate_id = $control_candidate_id) as weight_control
    from candidate_weights
    where run_id = $run_id and scenario_id = $scenario_id and route_id = $route_id
      and setting_id = $setting_id
    group by mode
),
final as (
    select pa.mode, pa.track_id, pa.track_id = 'AV' as is_av, pr.p,
           w.weight_joint, w.weight_control,
           k - 1 as point_index, pa.xy_m[2 * k - 1] as x_m, pa.xy_m[2 * k] as y_m
    from paths pa
    left join probs pr using (mode)
    left join weights w using (mode)
    , range(1, len(pa.xy_m) // 2 + 1) r(k)
)
select * from final order by is_av desc, track_id, mode, point_index
