-- Forecast sanity table: per run and predictor, metrics averaged equally over evaluation scenarios
-- (each scenario's row already averages its actors).
with final as (
    select
        fm.run_id, r.train_size, r.seed, fm.forecast,
        count(*) as n_scenarios,
        avg(fm.top1_ade_m order by fm.scenario_id) as top1_ade_m,
        avg(fm.min_ade_m order by fm.scenario_id) as min_ade_m,
        avg(fm.miss_rate order by fm.scenario_id) as miss_rate,
        avg(fm.diversity_m order by fm.scenario_id) as diversity_m,
        avg(fm.separated_modes order by fm.scenario_id) as separated_modes
    from forecast_metrics as fm
    join runs as r using (run_id)
    join scenarios as sc using (scenario_id)
    where sc.split_role = 'evaluation'
    group by all
)

select * from final
