-- Candidates averaged within each evaluation scenario (the paper's first averaging step for N_eff),
-- in candidate order so that the result does not depend on the order rows arrive in.
with final as (
    select
        cc.run_id, r.train_size, r.seed, cc.scenario_id, sc.stratum, cc.setting_id,
        s.tau_m, s.coupling_lambda, s.kind,
        count(*) as n_candidates,
        avg(cc.neff_joint order by cc.candidate_id) as neff_joint,
        avg(cc.neff_control order by cc.candidate_id) as neff_control,
        avg(cc.kl_joint_control order by cc.candidate_id) as kl_joint_control,
        avg(cc.tv_joint_control order by cc.candidate_id) as tv_joint_control
    from candidate_concentration as cc
    join runs as r using (run_id)
    join scenarios as sc using (scenario_id)
    join settings as s using (setting_id)
    where sc.split_role = 'evaluation'
    group by all
)

select * from final
