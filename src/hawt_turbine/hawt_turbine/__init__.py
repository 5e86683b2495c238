"""The turbine description shared by the simulator and the estimators."""
