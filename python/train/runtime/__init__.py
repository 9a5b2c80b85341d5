"""What talks to aerloc_node at run time: the LCM message types (messages), the node launcher
(node) and the MAVLink bridge to an autopilot."""
