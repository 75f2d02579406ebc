-- One row per (setting, run, scenario) of the `scenario_effects` view: the decision-funnel route
-- counts and the scenario regrets (routes averaged within the scenario, control minus joint).
-- The analysis reshapes these cells into dense (setting, run, scenario) arrays and resamples them.
-- No order: the analysis scatters the rows by key (`analysis.data._dense`); sorting the ~1M
-- rows of a paper-size study on the analysis's one thread took 1.3 s.
with final as (
    select
        setting_id,
        run_id,
        train_size,
        seed,
        scenario_id,
        stratum,
        regret_joint,
        regret_control,
        regret_diff,
        n_routes,
        n_cost_changed,
        n_rank_changed,
        n_preselection_changed,
        n_selection_changed,
        n_fallback_removed,
        n_fallback as n_fallback_routes,
        n_overlap_avoided,
        n_overlap_caused
    from mart_scenario_effects
)
select * from final
