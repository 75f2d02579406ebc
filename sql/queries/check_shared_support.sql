-- Routes where the joint and control arms disagree on fallback, or disagree with route_support,
-- or whose fallback disagrees with the candidates' support flags. Must return zero rows.
with arms as (
    select
        run_id, scenario_id, route_id, setting_id,
        bool_or(fallback) as any_fallback,
        bool_and(fallback) as all_fallback,
        count(*) as n_arms
    from route_decisions
    group by run_id, scenario_id, route_id, setting_id
),

support as (
    select cs.run_id, cs.scenario_id, c.route_id, bool_or(not cs.supported) as any_unsupported
    from candidate_support as cs
    join candidates as c on c.scenario_id = cs.scenario_id and c.candidate_id = cs.candidate_id
    group by cs.run_id, cs.scenario_id, c.route_id
),

final as (
    select a.*, rs.fallback as route_fallback, s.any_unsupported
    from arms as a
    left join route_support as rs
        on rs.run_id = a.run_id and rs.scenario_id = a.scenario_id and rs.route_id = a.route_id
    left join support as s
        on s.run_id = a.run_id and s.scenario_id = a.scenario_id and s.route_id = a.route_id
    where a.n_arms <> 2
        or a.any_fallback <> a.all_fallback
        or rs.fallback is null or rs.fallback <> a.any_fallback
        or s.any_unsupported is null or s.any_unsupported <> rs.fallback
)

select * from final
