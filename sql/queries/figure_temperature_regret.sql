-- Temperature sweep of the regret contrast at lambda = 1 (unit footprint, 6 s): the mean over runs
-- of each training size of the run-level contrast (control minus joint), at every evaluated tau.
with sweep as (
    select e.*, s.tau_m
    from run_effects e
    join settings s using (setting_id)
    where s.coupling_lambda = 1.0 and s.footprint_scale = 1.0 and s.horizon_s = 6.0
      and s.kind in ('grid', 'matching')
),
final as (
    select train_size, tau_m, setting_id, avg(regret_diff) as regret_diff, count(*) as n_runs
    from sweep
    group by train_size, tau_m, setting_id
)
select * from final order by train_size, tau_m
