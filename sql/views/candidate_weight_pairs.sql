-- Conditioned traffic-scene weights w_m(c) of both arms side by side (one row per mode), the
-- shared core of candidate_weights, candidate_concentration and candidate_costs.
-- Joint arm, Eq. (4): w_m(c) ∝ p_m k_m(c), k_m(c) = exp(-d(c, x_m) / tau).
-- Control arm, coupling C_lambda of Eq. (5) collapsed to the six traffic scenes (Eq. (3) at lambda = 1):
--   w_0 ∝ p_0 k_0,  w_j ∝ (1 - lambda) p_j k_j + lambda (p_j / L) A  (j >= 1),
--   A = sum_{i>=1} p_i k_i,  L = sum_{j>=1} p_j,  normalizer p_0 k_0 + A.
-- The fixed pair (mode 0 above) is the run's `run_controls.fixed_mode`: mode 0 when the run has no
-- row; NULL means no fixed pair, so every mode is re-paired (L = 1, normalizer A).
-- The per-candidate minimum distance is subtracted inside exp (it cancels in every ratio) so that
-- small tau cannot underflow every kernel to zero. Sums run in mode order (`sum(... order by mode)`)
-- so a stored mart is bit-identical however the facts were sharded.
with distances as (
    select
        run_id, scenario_id, candidate_id, mode, distance_m,
        distance_m - min(distance_m) over (partition by run_id, scenario_id, candidate_id) as excess_distance_m
    from av_mode_distances
),

kernels as (
    select
        d.run_id, d.scenario_id, d.candidate_id, d.mode, s.setting_id, s.coupling_lambda,
        p.p,
        p.p * exp(-d.excess_distance_m / s.tau_m) as pk,
        coalesce(d.mode = case when rc.run_id is null then 0 else rc.fixed_mode end, false) as is_fixed
    from distances as d
    join mode_probs as p using (run_id, scenario_id, mode)
    left join run_controls as rc on rc.run_id = d.run_id
    cross join settings as s
),

totals as (
    select
        run_id, scenario_id, candidate_id, setting_id,
        sum(case when is_fixed then pk else 0 end order by mode) as fixed_pk,
        sum(case when not is_fixed then pk else 0 end order by mode) as learned_pk,
        sum(case when not is_fixed then p else 0 end order by mode) as learned_p
    from kernels
    group by all
),

numerators as (
    select
        k.run_id, k.scenario_id, k.candidate_id, k.setting_id, k.mode,
        t.fixed_pk + t.learned_pk as normalizer,
        k.pk as joint_numerator,
        case
            when k.is_fixed then k.pk
            else (1 - k.coupling_lambda) * k.pk
                + k.coupling_lambda * coalesce(k.p / nullif(t.learned_p, 0), 0) * t.learned_pk
        end as control_numerator
    from kernels as k
    join totals as t using (run_id, scenario_id, candidate_id, setting_id)
),

final as (
    select
        n.run_id, n.scenario_id, c.route_id, n.candidate_id, n.setting_id, n.mode,
        n.joint_numerator / n.normalizer as weight_joint,
        n.control_numerator / n.normalizer as weight_control
    from numerators as n
    join candidates as c on c.scenario_id = n.scenario_id and c.candidate_id = n.candidate_id
)

select * from final
