-- The runs where the control selects differently most often at the reported settings (tau = 1 and 4 m).
with reported as (
    select * from run_effects where setting_id in ('tau1-lam1-fp1-h6', 'tau4-lam1-fp1-h6')
),

final as (
    select run_id, train_size, seed, tau_m, n_routes, selection_change_rate, regret_diff
    from reported
    order by selection_change_rate desc, run_id
)

select * from final
