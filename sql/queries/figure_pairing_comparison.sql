-- Coupling cells C_lambda(i, j) over AV mode i x traffic scene j of one scenario-run (Eq. 6), with
-- mode 0 the fixed constant-velocity pair: C(0, 0) = p_0 and no mixing of mode 0 with learned modes.
-- lambda = 0 is the learned same-index pairing, lambda = 1 the product control q_ij = p_i p_j / L (Eq. 1).
with probs as (
    select mode, p from mode_probs where run_id = $run_id and scenario_id = $scenario_id
),
learned_total as (
    select sum(p) as learned_mass from probs where mode >= 1
),
lambdas as (
    select unnest($lambdas::DOUBLE[]) as coupling_lambda
),
final as (
    select
        l.coupling_lambda,
        a.mode as av_mode,
        b.mode as traffic_scene,
        case
            when a.mode = 0 and b.mode = 0 then a.p
            when a.mode = 0 or b.mode = 0 then 0.0
            else (1.0 - l.coupling_lambda) * (case when a.mode = b.mode then a.p else 0.0 end)
                 + l.coupling_lambda * a.p * b.p / t.learned_mass
        end as coupling
    from probs a
    cross join probs b
    cross join learned_total t
    cross join lambdas l
)
select * from final order by coupling_lambda, av_mode, traffic_scene
