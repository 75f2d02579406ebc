-- Mean effective number of traffic modes N_eff of both arms vs tau against the product control (the
-- temperature sweep and the matching grid): candidates averaged within each evaluation scenario and
-- scenarios within each run (the `run_concentration` view), then runs within each training size
-- (paper, III-B). `on_grid` is the setting's in_tau_sweep flag (for the axis labels).
with per_run as (
    select r.run_id, r.train_size, r.tau_m, s.in_tau_sweep as on_grid, r.neff_joint, r.neff_control
    from mart_run_concentration as r
    join settings as s using (setting_id)
    where s.in_tau_sweep or s.in_matching
),
per_size as (
    select train_size, tau_m, on_grid, avg(neff_joint) as neff_joint, avg(neff_control) as neff_control,
           count(*) as n_runs
    from per_run
    group by train_size, tau_m, on_grid
),
final as (
    select train_size, tau_m, on_grid, 'joint' as arm, neff_joint as neff, n_runs from per_size
    union all
    select train_size, tau_m, on_grid, 'control' as arm, neff_control as neff, n_runs from per_size
)
select * from final order by train_size, arm, tau_m
