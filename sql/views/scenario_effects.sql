-- Routes averaged within each scenario, then control minus joint (negative favors the control).
-- The counts let the analysis rebuild route-weighted change rates under scenario resampling.
with final as (
    select
        run_id, train_size, seed, scenario_id, stratum, setting_id, tau_m, coupling_lambda, kind,
        avg(regret_joint) as regret_joint,
        avg(regret_control) as regret_control,
        avg(regret_control) - avg(regret_joint) as regret_diff,
        avg(overlap_control::double) - avg(overlap_joint::double) as overlap_diff,
        count(*) as n_routes,
        count(*) filter (where cost_changed) as n_cost_changed,
        count(*) filter (where rank_changed) as n_rank_changed,
        count(*) filter (where preselection_changed) as n_preselection_changed,
        count(*) filter (where selection_changed) as n_selection_changed,
        count(*) filter (where fallback) as n_fallback
    from route_contrasts
    group by all
)

select * from final
