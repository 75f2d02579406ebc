-- Every evaluated setting with its parameters, in a stable order.
with final as (
    select setting_id, tau_m, coupling_lambda, footprint_scale, horizon_s, kind
    from settings
)
select * from final
order by setting_id
