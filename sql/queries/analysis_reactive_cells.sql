-- One row per (setting, run, scenario) of `scenario_effects` (its mart) whose routes all have reactive outcomes:
-- the reactive regret contrast (routes averaged within the scenario, control minus joint, against
-- traffic that answers each selection) and the agreement counts of the routes whose selections
-- differ (see scenario_effects.sql). `analysis.reactive` reshapes them like `analysis_cells.sql`.
-- No order: the rows are scattered by key (`analysis.data._dense`).
with final as (
    select
        setting_id,
        run_id,
        train_size,
        seed,
        scenario_id,
        stratum,
        regret_diff,
        reactive_regret_diff,
        n_selection_changed,
        n_sign_agree,
        n_sign_disagree,
        n_sign_tied,
        n_sign_agree + n_sign_disagree + n_sign_tied as n_sign_compared,
        n_overlap_avoided,
        n_overlap_caused,
        n_reactive_overlap_avoided,
        n_reactive_overlap_caused,
        n_changed_recorded_overlaps,
        n_changed_reactive_avoids,
        n_changed_reactive_causes
    from mart_scenario_effects
    where n_reactive_scored = n_routes
)
select * from final
