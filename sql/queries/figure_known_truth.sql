-- The known-truth figure's points: per world coupling and forecaster kind, the regret contrast
-- (control minus joint) and the offline selection-change rate at the base setting with their crossed
-- 95% intervals, pooled over the group's runs (`intervals` rows of `python -m analysis.known_truth`,
-- estimand 'known_truth.<estimand>@<coupling>/<kind>'), and the dependence the world holds: the mean
-- mutual information of the oracle's joint (`oracle_dependence`).
with parsed as (
    select
        regexp_extract(i.estimand, '^known_truth\.([a-z_]+)@', 1) as measure,
        cast(regexp_extract(i.estimand, '@([^/]+)/', 1) as double) as world_coupling,
        regexp_extract(i.estimand, '/([a-z]+)$', 1) as forecaster_kind,
        i.estimate,
        i.lo,
        i.hi
    from intervals as i
    join settings as s using (setting_id)
    where i.estimand like 'known_truth.%'
        and s.is_base
        and i.method = 'crossed'
        and i.run_id is null
        and i.train_size is null
),
contrasts as (
    select measure, world_coupling, forecaster_kind, estimate, lo, hi
    from parsed
    where measure in ('regret_diff', 'selection_change_rate')
),
dependence as (
    select
        'mutual_information_bits' as measure,
        f.world_coupling,
        'oracle' as forecaster_kind,
        avg(d.mutual_information_bits order by d.run_id, d.scenario_id) as estimate,
        cast(null as double) as lo,
        cast(null as double) as hi
    from oracle_dependence as d
    join run_forecasters as f using (run_id)
    where f.world_coupling is not null
    group by f.world_coupling
),
final as (
    select * from contrasts
    union all
    select * from dependence
)
select * from final
order by measure, forecaster_kind, world_coupling
