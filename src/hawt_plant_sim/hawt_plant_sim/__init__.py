"""Linearized 6 MW wind turbine model and plant simulator node."""
