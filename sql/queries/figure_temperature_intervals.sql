-- Per-training-size intervals of the regret contrast, seed-t preferred over crossed where both exist.
with ranked as (
    select setting_id, train_size, method, estimate, lo, hi,
           row_number() over (
               partition by setting_id, train_size
               order by case method when 'seed_t' then 0 when 'crossed' then 1 else 2 end
           ) as preference
    from intervals
    where estimand = $estimand and run_id is null and train_size is not null
      and method in ('seed_t', 'crossed')
),
final as (
    select setting_id, train_size, method, lo, hi from ranked where preference = 1
)
select * from final order by setting_id, train_size
