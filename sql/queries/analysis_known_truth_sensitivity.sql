-- How many scenes the coupling changes: per world coupling, the share of evaluation scenes whose
-- recorded future differs by more than $threshold_m (any track, and the AV alone) from the world of
-- the lowest reference coupling generated from the same scene seeds (`world_differences`).
with lowest as (
    select min(reference_coupling) as reference_coupling
    from world_differences
),
final as (
    select
        d.world_coupling,
        d.reference_coupling,
        count(*) as n_compared_scenes,
        avg((d.max_difference_m > $threshold_m)::double) as sensitive_share,
        avg((d.av_max_difference_m > $threshold_m)::double) as av_sensitive_share
    from world_differences as d
    join lowest as l using (reference_coupling)
    group by d.world_coupling, d.reference_coupling
)
select * from final
order by world_coupling
