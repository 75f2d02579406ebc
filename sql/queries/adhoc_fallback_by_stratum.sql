-- Fallback rate by stratum (the support rule is setting-independent, so the base setting suffices).
with routes as (
    select c.*
    from mart_route_contrasts as c
    join settings as s using (setting_id)
    where s.is_base
),

final as (
    select stratum, count(*) as n_route_runs, avg(fallback::double) as fallback_rate
    from routes
    group by stratum
    order by fallback_rate desc
)

select * from final
