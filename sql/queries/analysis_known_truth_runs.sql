-- Runs with a known world: each run's forecaster kind and the coupling of the synthetic world it was
-- evaluated in (`run_forecasters`, schema 012). Runs without a coupling (AV2 data, a folder of
-- unknown world) have no known truth and are left out.
with final as (
    select f.run_id, f.forecaster_kind, f.world_coupling
    from run_forecasters as f
    join runs as r using (run_id)
    where f.world_coupling is not null
)
select * from final
order by world_coupling, forecaster_kind, run_id
