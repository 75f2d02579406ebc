-- Temperature sweep of the regret contrast against the product control (base footprint and horizon:
-- the temperature sweep and the matching grid): the mean over runs of each training size of the
-- run-level contrast (control minus joint), at every evaluated tau; `on_grid` and `reported` are the
-- setting's flags (in_tau_sweep, reported) for the axis labels.
with sweep as (
    select e.*, s.in_tau_sweep as on_grid, s.reported
    from mart_run_effects e
    join settings s using (setting_id)
    where s.in_tau_sweep or s.in_matching
),
final as (
    select train_size, tau_m, setting_id, on_grid, reported, avg(regret_diff) as regret_diff,
           count(*) as n_runs
    from sweep
    group by train_size, tau_m, setting_id, on_grid, reported
)
select * from final order by train_size, tau_m
