-- Effective number of traffic modes after candidate conditioning, by arm and tau (product control):
-- candidates averaged within scenarios, scenarios within runs, then runs.
with runs_at_lambda1 as (
    select * from run_concentration where coupling_lambda = 1
),

final as (
    select
        tau_m,
        avg(neff_joint) as neff_joint,
        avg(neff_control) as neff_control,
        avg(kl_joint_control) as kl_joint_control,
        count(*) as n_runs
    from runs_at_lambda1
    group by tau_m
    order by tau_m
)

select * from final
