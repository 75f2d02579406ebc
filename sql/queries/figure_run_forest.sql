-- Run-level regret contrasts (control minus joint, mean over scenarios) at lambda = 1 and each tau
-- of $taus_m; one row per run and tau. Intervals are joined separately (figure_run_forest_intervals).
with final as (
    select e.run_id, e.train_size, e.seed, e.setting_id, s.tau_m, e.n_scenarios, e.regret_diff
    from run_effects e
    join settings s using (setting_id)
    where list_contains($taus_m::DOUBLE[], s.tau_m) and s.coupling_lambda = 1.0
      and s.footprint_scale = 1.0 and s.horizon_s = 6.0
)
select * from final order by tau_m, train_size, seed, run_id
