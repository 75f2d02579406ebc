-- Per run and setting: mean scenario effect (scenarios weighted equally) and route-weighted rates.
with final as (
    select
        run_id, train_size, seed, setting_id, tau_m, coupling_lambda, kind,
        count(*) as n_scenarios,
        avg(regret_joint) as regret_joint,
        avg(regret_control) as regret_control,
        avg(regret_diff) as regret_diff,
        avg(overlap_diff) as overlap_diff,
        sum(n_selection_changed) / sum(n_routes) as selection_change_rate,
        sum(n_preselection_changed) / sum(n_routes) as preselection_change_rate,
        sum(n_rank_changed) / sum(n_routes) as rank_change_rate,
        sum(n_cost_changed) / sum(n_routes) as cost_change_rate,
        sum(n_fallback) / sum(n_routes) as fallback_rate,
        sum(n_routes) as n_routes
    from scenario_effects
    group by all
)

select * from final
