-- Decision changes for the scenario viewer: routes whose offline selection differs between the arms
-- at the base setting (`settings.is_base`), largest absolute regret difference first, ties broken by
-- ids; $limit rows. The reactive regrets (NULL without reactive outcomes) go in the viewer's subtitle.
with changes as (
    select c.run_id, c.train_size, c.seed, c.scenario_id, c.route_id, c.setting_id,
           c.regret_joint, c.regret_control, c.regret_control - c.regret_joint as regret_diff,
           c.reactive_regret_joint, c.reactive_regret_control
    from mart_route_contrasts c
    join settings s using (setting_id)
    where c.selection_changed and s.is_base
),
with_selections as (
    select ch.*, j.selected_candidate_id as joint_candidate_id, k.selected_candidate_id as control_candidate_id
    from changes ch
    join route_decisions j
      on j.run_id = ch.run_id and j.scenario_id = ch.scenario_id and j.route_id = ch.route_id
     and j.setting_id = ch.setting_id and j.arm = 'joint'
    join route_decisions k
      on k.run_id = ch.run_id and k.scenario_id = ch.scenario_id and k.route_id = ch.route_id
     and k.setting_id = ch.setting_id and k.arm = 'control'
),
final as (
    select * from with_selections
    order by abs(regret_diff) desc, run_id, scenario_id, route_id
    limit $limit
)
select * from final
