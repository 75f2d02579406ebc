-- Which (run, scenario) the pairing-comparison figure draws: the scenario-run with the largest
-- absolute regret difference at the base setting, so the heatmap shows a real decision change;
-- scenario-runs without effects rows come last, ties broken by ids.
with effects as (
    select e.run_id, e.scenario_id, abs(e.regret_diff) as abs_regret_diff
    from mart_scenario_effects e
    join settings s using (setting_id)
    where s.is_base
),
candidates as (
    select distinct p.run_id, p.scenario_id from mode_probs p
),
final as (
    select c.run_id, c.scenario_id, e.abs_regret_diff
    from candidates c
    left join effects e using (run_id, scenario_id)
    order by e.abs_regret_diff desc nulls last, c.run_id, c.scenario_id
    limit 1
)
select * from final
