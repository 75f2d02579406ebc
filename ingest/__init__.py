"""Reading AV2 scenarios (real or synthetic) into the AV frame, and the driver that feeds the warehouse."""
