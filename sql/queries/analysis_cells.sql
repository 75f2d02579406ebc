-- One row per (setting, run, scenario): the decision-funnel route counts and the scenario regrets.
-- The analysis reshapes these cells into dense (setting, run, scenario) arrays and resamples them.
-- A fallback removal is a pre-fallback selection change that the offline (post-fallback) selection
-- no longer shows. Overlap changes count routes whose recorded-traffic overlap differs between arms;
-- 'avoided' means the joint selection overlaps and the control's does not.
with route_counts as (
    select
        setting_id,
        run_id,
        scenario_id,
        count(*) as n_routes,
        count(*) filter (where cost_changed) as n_cost_changed,
        count(*) filter (where rank_changed) as n_rank_changed,
        count(*) filter (where preselection_changed) as n_preselection_changed,
        count(*) filter (where selection_changed) as n_selection_changed,
        count(*) filter (where preselection_changed and not selection_changed) as n_fallback_removed,
        count(*) filter (where fallback) as n_fallback_routes,
        count(*) filter (where overlap_joint and not overlap_control) as n_overlap_avoided,
        count(*) filter (where overlap_control and not overlap_joint) as n_overlap_caused
    from route_contrasts
    group by setting_id, run_id, scenario_id
),
final as (
    select
        e.setting_id,
        e.run_id,
        e.train_size,
        e.seed,
        e.scenario_id,
        e.stratum,
        e.regret_joint,
        e.regret_control,
        e.regret_diff,
        r.n_routes,
        r.n_cost_changed,
        r.n_rank_changed,
        r.n_preselection_changed,
        r.n_selection_changed,
        r.n_fallback_removed,
        r.n_fallback_routes,
        r.n_overlap_avoided,
        r.n_overlap_caused
    from scenario_effects e
    join route_counts r using (setting_id, run_id, scenario_id)
)
select * from final
order by setting_id, run_id, scenario_id
