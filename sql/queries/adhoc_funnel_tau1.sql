-- The decision funnel at the base setting (tau = 1 m, product control, unit footprint, 6 s), pooled
-- over runs: routes whose relative costs, some rank, the pre-fallback selection and the offline
-- selection change.
with routes as (
    select c.*
    from mart_route_contrasts as c
    join settings as s using (setting_id)
    where s.is_base
),

final as (
    select
        train_size,
        count(*) as n_routes,
        avg(cost_changed::double) as cost_changed_rate,
        avg(rank_changed::double) as rank_changed_rate,
        avg(preselection_changed::double) as preselection_changed_rate,
        avg(selection_changed::double) as selection_changed_rate,
        count(*) filter (where preselection_changed and not selection_changed) as removed_by_fallback
    from routes
    group by rollup (train_size)
    order by train_size nulls last
)

select * from final
