-- The qualitative decision change: at the given setting, the route with an offline selection change,
-- no fallback, and the largest absolute recorded-regret difference between the arms' selections;
-- ties broken by (run_id, scenario_id, route_id).
with changed as (
    select
        run_id,
        scenario_id,
        route_id,
        setting_id,
        regret_joint,
        regret_control,
        abs(regret_control - regret_joint) as abs_regret_diff
    from mart_route_contrasts
    where setting_id = $setting_id and selection_changed and not fallback
),
final as (
    select * from changed
    order by abs_regret_diff desc, run_id, scenario_id, route_id
    limit 1
)
select * from final
