-- Run-level regret contrasts (control minus joint, mean over scenarios) at each reported setting
-- (`settings.reported`); one row per run and tau. Intervals are joined separately
-- (figure_run_forest_intervals).
with final as (
    select e.run_id, e.train_size, e.seed, e.setting_id, s.tau_m, e.n_scenarios, e.regret_diff
    from mart_run_effects e
    join settings s using (setting_id)
    where s.reported
)
select * from final order by tau_m, train_size, seed, run_id
