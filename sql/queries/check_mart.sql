-- Cells where the stored mart {{mart}} differs from the {{view}} view (warehouse.marts), keyed by
-- the view's grain ({{keys}}); every other column, whatever the view holds, is compared:
-- non-numbers exactly (NULL as the text NULL), numbers within $tolerance relative (a mart sums the
-- same floats in another order than the full view, which moves the last digit: measured <= 2e-15).
-- A row on one side only shows as cells with the other side NULL; a repeated key as n_stored <>
-- n_derived.
-- A template: `warehouse.marts.check_sql(view)` fills {{mart}}, {{view}} and {{keys}} (the grain in
-- `warehouse.marts.MART_KEYS`). Must return zero rows.
with stored as (
    unpivot (
        select
            {{keys}},
            count(*) over (partition by {{keys}})::varchar as n_rows,
            coalesce(columns(* exclude ({{keys}}))::varchar, 'NULL')
        from {{mart}}
    ) on columns(* exclude ({{keys}})) into name column_name value text_value
),

derived as (
    unpivot (
        select
            {{keys}},
            count(*) over (partition by {{keys}})::varchar as n_rows,
            coalesce(columns(* exclude ({{keys}}))::varchar, 'NULL')
        from {{view}}
    ) on columns(* exclude ({{keys}})) into name column_name value text_value
),

cells as (
    select
        {{keys}}, column_name,
        s.text_value as stored_value, d.text_value as derived_value,
        try_cast(s.text_value as double) as stored_number,
        try_cast(d.text_value as double) as derived_number,
        s.column_name is not null as in_stored, d.column_name is not null as in_derived
    from stored as s
    full join derived as d using ({{keys}}, column_name)
),

final as (
    select {{keys}}, column_name, stored_value, derived_value
    from cells
    where not in_stored or not in_derived
        or (stored_number is null or derived_number is null)
            and stored_value is distinct from derived_value
        or abs(stored_number - derived_number)
            > $tolerance * greatest(1.0, abs(stored_number), abs(derived_number))
)

select * from final
order by all
