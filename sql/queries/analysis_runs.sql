-- Trained runs in a stable order: by training size, then seed.
with final as (
    select run_id, train_size, seed
    from runs
)
select * from final
order by train_size, seed, run_id
