-- The AV-traffic dependence held by the oracle's joint, per world coupling: scenario means of the
-- mutual information between the AV's and the traffic's outcome over the oracle's continuations
-- (`oracle_dependence`, plug-in and Miller-Madow), and the share of evaluation scenarios whose
-- recorded future lies within the oracle's support. One row per world coupling with an oracle run.
with oracle as (
    select d.*, f.world_coupling
    from oracle_dependence as d
    join run_forecasters as f using (run_id)
    where f.world_coupling is not null
),
final as (
    select
        world_coupling,
        count(distinct run_id) as n_oracle_runs,
        count(*) as n_dependence_scenarios,
        avg(mutual_information_bits order by run_id, scenario_id) as mutual_information_bits,
        avg(mutual_information_mm_bits order by run_id, scenario_id) as mutual_information_mm_bits,
        avg(recorded_in_support::double order by run_id, scenario_id) as recorded_in_support_share
    from oracle
    group by world_coupling
)
select * from final
order by world_coupling
