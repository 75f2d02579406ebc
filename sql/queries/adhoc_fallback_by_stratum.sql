-- Fallback rate by stratum (the support rule is setting-independent, so one setting suffices).
with routes as (
    select * from route_contrasts where setting_id = 'tau1-lam1-fp1-h6'
),

final as (
    select stratum, count(*) as n_route_runs, avg(fallback::double) as fallback_rate
    from routes
    group by stratum
    order by fallback_rate desc
)

select * from final
