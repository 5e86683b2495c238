"""Interacting multiple-model FDI of pitch actuator gain and delay faults."""
