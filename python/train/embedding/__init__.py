"""Paper 1 §IV: the image/map embedding. Training pairs and their augmentation (data,
photometric), the two branches (model, efficientnet), the triplet loss (loss, eq. 1), the
training task (task) and the export of both branches to ONNX (export)."""
