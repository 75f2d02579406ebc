-- The paper's descriptive numbers beside this study's, one row per quantity of paper_description
-- (its paper_* columns, unit and definition). value is a mean, a share or a count, lo / hi a range,
-- n what it is taken over (scenes, runs, route/run selection changes). paper_sized says whether the
-- study has the paper's size (1,400 evaluation and 300 support-development scenes, 12 trained
-- runs), i.e. whether counts compare as counts; means, shares and ranges compare at any size only
-- when the data are AV2 validation scenes: data_source names the runs' data sources
-- (run_data_sources; 'unknown' for runs evaluated before it, joined with '+' when they differ).
-- Scenario facts NULL from an older ingest (before schema version 9) are left out of both the count
-- and n (value NULL when no scenario has them). Float sums and means add in a stated order, so
-- the value does not depend on the order the rows were stored in.
with evaluation as (
    select * from scenarios where split_role = 'evaluation'
),

scene_candidates as (
    select e.scenario_id, coalesce(sum(r.n_candidates), 0) as n_candidates
    from evaluation as e
    left join routes as r on r.scenario_id = e.scenario_id
    group by e.scenario_id
),

base_changes as (
    select
        sum(n_fallback_removed) as n_fallback_removed,
        sum(n_preselection_changed) as n_preselection_changed
    from scenario_effects
    where setting_id in (select setting_id from settings where is_base)
),

run_matching_min as (
    select c.run_id, min(c.neff_control) as neff_control_min
    from run_concentration as c
    join settings as s on s.setting_id = c.setting_id
    where s.in_matching
    group by c.run_id
),

size as (
    select
        (select count(*) from scenarios where split_role = 'evaluation') as n_evaluation,
        (select count(*) from scenarios where split_role = 'support_dev') as n_support_dev,
        (select count(*) from runs where source = 'trained') as n_trained_runs,
        (
            select coalesce(string_agg(distinct coalesce(d.data_source, 'unknown'), '+'
                order by coalesce(d.data_source, 'unknown')), 'no runs')
            from runs as r left join run_data_sources as d on d.run_id = r.run_id
        ) as data_source
),

study as (
    select 'candidates_per_scene' as quantity, avg(n_candidates)::double as value,
        min(n_candidates)::double as lo, max(n_candidates)::double as hi, count(*) as n
    from scene_candidates
    union all
    select
        'traffic_future_availability',
        sum(future_availability * n_traffic order by scenario_id) / nullif(sum(n_traffic), 0), null, null,
        count(*)
    from evaluation
    union all
    select
        'scenarios_traffic_future_complete',
        case when count(traffic_future_complete) > 0
            then (count(*) filter (where traffic_future_complete))::double end, null, null,
        count(traffic_future_complete)
    from evaluation
    union all
    select
        'scenes_observed_actor_within_20m',
        case when count(traffic_future_complete) > 0
            then (count(*) filter (where nearest_traffic_distance_m <= 20.0))::double end, null, null,
        count(traffic_future_complete)
    from evaluation
    union all
    select
        'support_threshold_m', avg(support_threshold_m order by run_id), min(support_threshold_m),
        max(support_threshold_m), count(*)
    from runs
    union all
    select 'fallback_removals', n_fallback_removed::double, null, null, n_preselection_changed
    from base_changes
    union all
    select 'control_neff_matching_min', avg(neff_control_min order by run_id), min(neff_control_min),
        max(neff_control_min), count(*)
    from run_matching_min
),

final as (
    select
        p.position, st.quantity, st.value, st.lo, st.hi, st.n::bigint as n, p.unit,
        p.paper_value, p.paper_lo, p.paper_hi, p.paper_n,
        z.n_evaluation = 1400 and z.n_support_dev = 300 and z.n_trained_runs = 12 as paper_sized,
        z.data_source,
        p.definition
    from study as st
    join paper_description as p on p.quantity = st.quantity
    cross join size as z
    order by p.position
)

select * from final
