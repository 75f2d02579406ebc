-- Candidate-conditioned concentration averaged over the candidates of each evaluation scenario
-- (the `scenario_concentration` view), one row per (setting, run, scenario); scenarios within runs
-- and runs are averaged afterwards in numpy.
-- No order: the rows are scattered by key (`analysis.data._dense`).
select
    setting_id,
    run_id,
    scenario_id,
    neff_joint,
    neff_control,
    kl_joint_control as kl,
    tv_joint_control as tv
from mart_scenario_concentration
