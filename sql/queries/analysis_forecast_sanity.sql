-- Actor-level forecast metrics averaged over evaluation scenarios within each run (the
-- `forecast_sanity` view), then over seeds in numpy.
select train_size, seed, run_id, forecast, n_scenarios,
    top1_ade_m, min_ade_m, miss_rate, diversity_m, separated_modes
from forecast_sanity
order by train_size, forecast, seed, run_id
