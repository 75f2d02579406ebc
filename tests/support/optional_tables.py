"""Tables a plain study leaves empty, so checks that every table got rows leave them out.

`oracle_dependence` is written only for oracle runs and `world_differences` only by `pairing
validate` (worlds of several couplings); `interval_calibration` only by `analysis.calibration` on an
oracle pool. Their own tests (tests/ingest/test_oracle_modes.py, tests/pairing/test_validate.py,
tests/analysis/test_calibration.py) check that they are filled.
"""

KNOWN_TRUTH_ONLY = ("oracle_dependence", "world_differences", "interval_calibration")
