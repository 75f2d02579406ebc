-- Per run and setting: mean scenario effect (scenarios weighted equally, averaged in scenario order
-- so a stored mart is the same bytes however the facts were sharded) and route-weighted rates.
-- reactive_*: the same means under the reactive outcomes (NULL when no scenario has them);
-- sign_agreement_rate: of the changed routes with both kinds, the share whose recorded and reactive
-- regret contrasts have the same strict sign (NULL without such a route).
with final as (
    select
        run_id, train_size, seed, setting_id, tau_m, coupling_lambda, kind,
        count(*) as n_scenarios,
        avg(regret_joint order by scenario_id) as regret_joint,
        avg(regret_control order by scenario_id) as regret_control,
        avg(regret_diff order by scenario_id) as regret_diff,
        avg(overlap_diff order by scenario_id) as overlap_diff,
        sum(n_selection_changed) / sum(n_routes) as selection_change_rate,
        sum(n_preselection_changed) / sum(n_routes) as preselection_change_rate,
        sum(n_rank_changed) / sum(n_routes) as rank_change_rate,
        sum(n_cost_changed) / sum(n_routes) as cost_change_rate,
        sum(n_fallback) / sum(n_routes) as fallback_rate,
        sum(n_routes) as n_routes,
        avg(reactive_regret_joint order by scenario_id) as reactive_regret_joint,
        avg(reactive_regret_control order by scenario_id) as reactive_regret_control,
        avg(reactive_regret_diff order by scenario_id) as reactive_regret_diff,
        avg(reactive_overlap_diff order by scenario_id) as reactive_overlap_diff,
        sum(n_sign_agree) / nullif(sum(n_sign_agree + n_sign_disagree + n_sign_tied), 0)
            as sign_agreement_rate
    from scenario_effects
    group by all
)

select * from final
