-- Actor-level forecast metrics averaged over scenarios within each run (then over seeds in numpy).
with per_run as (
    select
        run_id,
        forecast,
        count(*) as n_scenarios,
        avg(top1_ade_m) as top1_ade_m,
        avg(min_ade_m) as min_ade_m,
        avg(miss_rate) as miss_rate,
        avg(diversity_m) as diversity_m,
        avg(separated_modes) as separated_modes
    from forecast_metrics
    group by run_id, forecast
),
final as (
    select r.train_size, r.seed, p.*
    from per_run p
    join runs r using (run_id)
)
select * from final
order by train_size, forecast, seed, run_id
