-- Conditioned traffic-scene weights w_m(c) of both arms at every setting.
-- Joint arm, Eq. (4): w_m(c) ∝ p_m k_m(c), k_m(c) = exp(-d(c, x_m) / tau).
-- Control arm, coupling C_lambda of Eq. (5) collapsed to the six traffic scenes (Eq. (3) at lambda = 1):
--   w_0 ∝ p_0 k_0,  w_j ∝ (1 - lambda) p_j k_j + lambda (p_j / L) A  (j >= 1),
--   A = sum_{i>=1} p_i k_i,  L = sum_{j>=1} p_j,  normalizer p_0 k_0 + A.
-- The fixed pair is the run's run_controls.fixed_mode (mode 0 without a row; NULL: all modes re-paired).
-- The per-candidate minimum distance is subtracted inside exp (it cancels in every ratio) so that
-- small tau cannot underflow every kernel to zero.
with pairs as (
    select * from candidate_weight_pairs
),

final as (
    select run_id, scenario_id, route_id, candidate_id, setting_id, 'joint' as arm, mode, weight_joint as weight
    from pairs
    union all
    select run_id, scenario_id, route_id, candidate_id, setting_id, 'control' as arm, mode, weight_control as weight
    from pairs
)

select * from final
