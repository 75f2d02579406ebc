-- One row per (setting, run, scenario): the decision-funnel route counts and the scenario regrets.
-- The analysis reshapes these cells into dense (setting, run, scenario) arrays and resamples them.
-- Regrets average routes within the scenario exactly as `scenario_effects` does (control minus
-- joint), computed here in the same pass as the counts so route_contrasts is evaluated once.
-- A fallback removal is a pre-fallback selection change that the offline (post-fallback) selection
-- no longer shows. 'Avoided' overlaps: the joint selection overlaps recorded traffic, the control's
-- does not; 'caused' the reverse.
with final as (
    select
        setting_id,
        run_id,
        any_value(train_size) as train_size,
        any_value(seed) as seed,
        scenario_id,
        any_value(stratum) as stratum,
        avg(regret_joint) as regret_joint,
        avg(regret_control) as regret_control,
        avg(regret_control) - avg(regret_joint) as regret_diff,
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
)
select * from final
order by setting_id, run_id, scenario_id
