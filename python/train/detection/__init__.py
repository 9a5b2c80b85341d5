"""Paper 2: object detection (buildings, docs/detection.md): labels from the map, the detector
network and its loss, its training task, metrics and export."""
