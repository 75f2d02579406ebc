-- Scenarios averaged within each run (second averaging step for N_eff); runs are averaged by the reader.
with final as (
    select
        run_id, train_size, seed, setting_id, tau_m, coupling_lambda, kind,
        count(*) as n_scenarios,
        avg(neff_joint order by scenario_id) as neff_joint,
        avg(neff_control order by scenario_id) as neff_control,
        avg(kl_joint_control order by scenario_id) as kl_joint_control,
        avg(tv_joint_control order by scenario_id) as tv_joint_control
    from scenario_concentration
    group by all
)

select * from final
