"""The paper's localisation experiment on simulated flights (``python -m train.flights``,
``python -m train.evaluate flights``; docs/evaluation.md): the plan and its inputs (plan), one
trajectory through aerloc_node (worker), the summary (summary), its tables (tables) and figures
(figures), and the command that runs them (command)."""
