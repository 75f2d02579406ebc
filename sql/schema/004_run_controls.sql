-- The control arm's fixed pair per run. Runs without a row keep mode 0 (the package's constant-velocity
-- pair); a NULL fixed_mode re-pairs all six modes. A table of its own, not a `runs` column, so
-- existing writers of `runs` keep their exact column set.

create table run_controls (
    run_id varchar primary key references runs (run_id),
    fixed_mode integer check (fixed_mode between 0 and 5)
);
comment on table run_controls is 'Which scene mode the control arm keeps as a fixed pair; a run without a row keeps mode 0.';
comment on column run_controls.run_id is 'Run the control setting belongs to.';
comment on column run_controls.fixed_mode is 'Mode index kept out of the re-pairing (0..5); NULL re-pairs all six modes (q_ij = p_i p_j).';
