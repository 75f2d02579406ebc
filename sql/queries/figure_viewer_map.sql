-- Map polylines of one scenario as points in drawing order (AV frame, metres).
with elements as (
    select element_id, kind, xy_m from map_geometry where scenario_id = $scenario_id
),
final as (
    select e.element_id, e.kind, k - 1 as point_index, e.xy_m[2 * k - 1] as x_m, e.xy_m[2 * k] as y_m
    from elements e, range(1, len(e.xy_m) // 2 + 1) r(k)
)
select * from final order by kind, element_id, point_index
