-- Decision funnel of the product control at each reported setting (`settings.reported`), pooled over
-- runs: how many route/run evaluations change relative costs, a rank, the pre-fallback and the offline
-- selection.
with reported as (
    select c.*
    from mart_route_contrasts as c
    join settings as s using (setting_id)
    where s.reported
),
counts as (
    select
        tau_m,
        count(*) as n_routes,
        count(*) filter (where cost_changed) as n_cost_changed,
        count(*) filter (where rank_changed) as n_rank_changed,
        count(*) filter (where preselection_changed) as n_preselection_changed,
        count(*) filter (where selection_changed) as n_selection_changed,
        count(distinct run_id) as n_runs
    from reported
    group by tau_m
),
stages as (
    select tau_m, n_runs, n_routes, 1 as stage_index, 'routes evaluated' as stage, n_routes as n from counts
    union all select tau_m, n_runs, n_routes, 2, 'relative costs changed', n_cost_changed from counts
    union all select tau_m, n_runs, n_routes, 3, 'rank changed', n_rank_changed from counts
    union all select tau_m, n_runs, n_routes, 4, 'pre-fallback selection changed', n_preselection_changed from counts
    union all select tau_m, n_runs, n_routes, 5, 'offline selection changed', n_selection_changed from counts
),
final as (
    select tau_m, stage_index, stage, n, n_routes, n::DOUBLE / n_routes as fraction, n_runs
    from stages
)
select * from final order by tau_m, stage_index
