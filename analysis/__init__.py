"""Study analysis over the warehouse: decision funnel, bootstrap and seed-t intervals, sweeps and tables."""
