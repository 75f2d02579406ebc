-- Fixed-run scenario-bootstrap intervals of the run-level regret contrast, as written by `analysis`.
with final as (
    select run_id, setting_id, estimate, lo, hi, replicates
    from intervals
    where method = 'fixed_run' and estimand = $estimand and run_id is not null
)
select * from final order by setting_id, run_id
