-- Offline selection-change rate over the lambda x tau grid, route-weighted and pooled over runs.
with grid as (
    select e.*
    from mart_run_effects as e
    join settings as s using (setting_id)
    where s.in_grid
),

final as (
    select
        coupling_lambda, tau_m,
        sum(selection_change_rate * n_routes) / sum(n_routes) as selection_change_rate,
        avg(regret_diff) as mean_run_regret_diff
    from grid
    group by coupling_lambda, tau_m
    order by coupling_lambda, tau_m
)

select * from final
