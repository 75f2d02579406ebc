-- Effective number of traffic modes after candidate conditioning, by arm and tau against the product
-- control (the temperature sweep and the matching grid): candidates averaged within scenarios,
-- scenarios within runs, then runs.
with runs_at_product_control as (
    select r.*
    from mart_run_concentration as r
    join settings as s using (setting_id)
    where s.in_tau_sweep or s.in_matching
),

final as (
    select
        tau_m,
        avg(neff_joint) as neff_joint,
        avg(neff_control) as neff_control,
        avg(kl_joint_control) as kl_joint_control,
        count(*) as n_runs
    from runs_at_product_control
    group by tau_m
    order by tau_m
)

select * from final
