-- Mean effective number of traffic modes N_eff of both arms vs tau at lambda = 1: candidates averaged
-- within each scenario, scenarios within each run, then runs within each training size (paper, III-B).
with reported as (
    select c.*, s.tau_m
    from candidate_concentration c
    join settings s using (setting_id)
    where s.coupling_lambda = 1.0 and s.footprint_scale = 1.0 and s.horizon_s = 6.0
      and s.kind in ('grid', 'matching')
),
per_scenario as (
    select run_id, scenario_id, tau_m, avg(neff_joint) as neff_joint, avg(neff_control) as neff_control
    from reported group by run_id, scenario_id, tau_m
),
per_run as (
    select run_id, tau_m, avg(neff_joint) as neff_joint, avg(neff_control) as neff_control
    from per_scenario group by run_id, tau_m
),
per_size as (
    select r.train_size, p.tau_m, avg(p.neff_joint) as neff_joint, avg(p.neff_control) as neff_control,
           count(*) as n_runs
    from per_run p join runs r using (run_id)
    group by r.train_size, p.tau_m
),
final as (
    select train_size, tau_m, 'joint' as arm, neff_joint as neff, n_runs from per_size
    union all
    select train_size, tau_m, 'control' as arm, neff_control as neff, n_runs from per_size
)
select * from final order by train_size, arm, tau_m
