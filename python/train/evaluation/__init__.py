"""Evaluation: trajectory metrics (metrics), the ``evaluate`` command and its retrieval recall,
the simulated flights through aerloc_node (flights), the comparison of measurement kinds
(comparison), the likelihood calibration (calibrate) and the demo (demo)."""
