-- Concentration of each candidate's conditioned weights: N_eff = exp(entropy) per arm (Sec. on
-- effective modes), KL(joint || control) and total variation between the arms. 0 log 0 = 0.
-- Sums run in mode order, so the result does not depend on the order rows arrive in.
with paired as (
    select * from candidate_weight_pairs
),

final as (
    select
        run_id, scenario_id, route_id, candidate_id, setting_id,
        exp(-sum(case when weight_joint > 0 then weight_joint * ln(weight_joint) else 0 end order by mode)) as neff_joint,
        exp(-sum(case when weight_control > 0 then weight_control * ln(weight_control) else 0 end order by mode)) as neff_control,
        sum(case when weight_joint > 0 then weight_joint * ln(weight_joint / weight_control) else 0 end order by mode)
            as kl_joint_control,
        0.5 * sum(abs(weight_joint - weight_control) order by mode) as tv_joint_control
    from paired
    group by run_id, scenario_id, route_id, candidate_id, setting_id
)

select * from final
