-- Candidate-conditioned concentration averaged over the candidates of each scenario, one row per
-- (setting, run, scenario); scenarios within runs and runs are averaged afterwards in numpy.
with final as (
    select
        setting_id,
        run_id,
        scenario_id,
        avg(neff_joint) as neff_joint,
        avg(neff_control) as neff_control,
        avg(kl_joint_control) as kl,
        avg(tv_joint_control) as tv
    from candidate_concentration
    group by setting_id, run_id, scenario_id
)
select * from final
order by setting_id, run_id, scenario_id
