"""Launcher, recorder, player, replay and the hawt command."""
