"""The fixed candidate planner: pure numpy, reads forecasts through `models.forecast` only."""
