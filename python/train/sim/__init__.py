"""Simulation: test areas (area), appearance variants of their aerial image (appearance) and
simulated flights rendered into camera frames (simulate)."""
