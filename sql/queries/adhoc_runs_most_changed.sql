-- The runs where the control selects differently most often at the reported settings.
with reported as (
    select e.*
    from mart_run_effects as e
    join settings as s using (setting_id)
    where s.reported
),

final as (
    select run_id, train_size, seed, tau_m, n_routes, selection_change_rate, regret_diff
    from reported
    order by selection_change_rate desc, run_id
)

select * from final
