-- Routes averaged within each scenario (in route order, so a stored mart is the same bytes however
-- the facts were sharded), then control minus joint (negative favors the control).
-- The counts let the analysis rebuild route-weighted change rates under scenario resampling.
-- A fallback removal is a pre-fallback selection change that the offline (post-fallback) selection
-- no longer shows. 'Avoided' overlaps: the joint selection overlaps recorded traffic, the control's
-- does not; 'caused' the reverse.
-- The reactive_* columns are the same under the reactive outcomes (route_contrasts.reactive_*);
-- n_reactive_scored counts the routes that have them (0 for a scenario ingested without them, whose
-- reactive means are NULL). Agreement of the two kinds on the routes whose offline selections differ
-- (analysis.reactive): n_sign_agree / n_sign_disagree / n_sign_tied count those routes whose recorded
-- and reactive regret contrasts (control minus joint) have the same strict sign, opposite strict
-- signs, or a zero; n_changed_recorded_overlaps counts their selections (both arms) that overlap
-- recorded traffic, n_changed_reactive_avoids those of them that do not overlap their reactive
-- traffic, n_changed_reactive_causes the selections that overlap reactive but not recorded traffic.
with final as (
    select
        run_id, train_size, seed, scenario_id, stratum, setting_id, tau_m, coupling_lambda, kind,
        avg(regret_joint order by route_id) as regret_joint,
        avg(regret_control order by route_id) as regret_control,
        avg(regret_control order by route_id) - avg(regret_joint order by route_id) as regret_diff,
        avg(overlap_control::double order by route_id) - avg(overlap_joint::double order by route_id) as overlap_diff,
        count(*) as n_routes,
        count(*) filter (where cost_changed) as n_cost_changed,
        count(*) filter (where rank_changed) as n_rank_changed,
        count(*) filter (where preselection_changed) as n_preselection_changed,
        count(*) filter (where selection_changed) as n_selection_changed,
        count(*) filter (where preselection_changed and not selection_changed) as n_fallback_removed,
        count(*) filter (where fallback) as n_fallback,
        count(*) filter (where overlap_joint and not overlap_control) as n_overlap_avoided,
        count(*) filter (where overlap_control and not overlap_joint) as n_overlap_caused,
        avg(reactive_regret_joint order by route_id) as reactive_regret_joint,
        avg(reactive_regret_control order by route_id) as reactive_regret_control,
        avg(reactive_regret_control order by route_id) - avg(reactive_regret_joint order by route_id) as reactive_regret_diff,
        avg(reactive_overlap_control::double order by route_id) - avg(reactive_overlap_joint::double order by route_id) as reactive_overlap_diff,
        count(reactive_regret_joint) filter (where reactive_regret_control is not null) as n_reactive_scored,
        count(*) filter (where reactive_overlap_joint and not reactive_overlap_control) as n_reactive_overlap_avoided,
        count(*) filter (where reactive_overlap_control and not reactive_overlap_joint) as n_reactive_overlap_caused,
        count(*) filter (where selection_changed and agreement > 0) as n_sign_agree,
        count(*) filter (where selection_changed and agreement < 0) as n_sign_disagree,
        count(*) filter (where selection_changed and agreement = 0) as n_sign_tied,
        coalesce(sum(overlap_joint::int + overlap_control::int) filter (where selection_changed), 0)
            as n_changed_recorded_overlaps,
        coalesce(sum(
            (overlap_joint and not reactive_overlap_joint)::int
            + (overlap_control and not reactive_overlap_control)::int
        ) filter (where selection_changed), 0) as n_changed_reactive_avoids,
        coalesce(sum(
            (reactive_overlap_joint and not overlap_joint)::int
            + (reactive_overlap_control and not overlap_control)::int
        ) filter (where selection_changed), 0) as n_changed_reactive_causes
    from (
        select
            *,
            sign(regret_control - regret_joint) * sign(reactive_regret_control - reactive_regret_joint)
                as agreement
        from route_contrasts
    )
    group by all
)

select * from final
