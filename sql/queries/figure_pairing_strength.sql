-- Offline selection-change rate along the pairing-strength sweep (Eq. 5): route-weighted over all
-- scenarios and runs of a training size, per coupling lambda of the grid at each reported tau. The
-- comparator is the joint arm (lambda = 0) at the same tau, so lambda = 0 itself gives no change.
with reported_taus as (
    select distinct tau_m from settings where reported
),
sweep as (
    select c.*
    from mart_route_contrasts c
    join settings s using (setting_id)
    where s.in_grid and c.tau_m in (select tau_m from reported_taus)
),
final as (
    select
        train_size,
        tau_m,
        coupling_lambda,
        count(*) as n_routes,
        count(*) filter (where selection_changed) as n_selection_changed,
        (count(*) filter (where selection_changed))::DOUBLE / count(*) as selection_change_rate,
        count(distinct run_id) as n_runs
    from sweep
    group by train_size, tau_m, coupling_lambda
)
select * from final order by tau_m, train_size, coupling_lambda
