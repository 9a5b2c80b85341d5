"""Building detector: the object detection of the second reference paper (issue 7).

The paper counts YOLOv3 detections trained on xView; here the objects are what the map shows
as objects, building footprints, and the labels come for free from the map half of each train
tile (train.terrain.classes: building pixels → connected components). The detector is a compact
CenterNet ("Objects as Points", Zhou et al. 2019): a centre heatmap per class trained with the
penalty-reduced focal loss, plus a box (offset and size) regressed at each centre. The C++
side only counts heatmap peaks (docs/model_format.md, "Object detector"); the boxes give the
precision and recall at IoU 0.5 reported here. Data, label quality and results:
docs/detection.md.

    python -m train.train --config train/configs/detector.yaml --out ../runs/detector-1000
    python -m train.export --run ../runs/detector-1000       (threshold, models/detector.onnx)
    python -m train.evaluate detector --models ../models     (models/detector_val.json)
    python -m train.detector [--figure PNG] [--models ../models]   (label statistics)
"""
