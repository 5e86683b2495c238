"""Kalman-filter fault detection and identification of the pitch actuator gain."""
