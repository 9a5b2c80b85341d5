"""Terrain classification (the second reference paper's SAT6-style CNN; issue 7, docs/terrain.md).

    python -m train.train --config train/configs/terrain.yaml --out ../runs/terrain
    python -m train.export --run ../runs/terrain --out ../models        (models/terrain.onnx)
    python -m train.evaluate terrain --models ../models --out ../models/terrain_val.json

Samples are 28×28-pixel aerial patches of the train tiles at their native ~0.9 m/px (the paper:
28×28 at 1 m/px). The label is the decoded map class (train.terrain.classes) of the patch's central
stride×stride (4×4 px) block, by majority: that block is exactly the ground one output cell of
the fully convolutional network stands for (cells tile the input in stride×stride blocks), and a
majority over 16 px is robust to the one-pixel rounding of the decoded class boundaries and to
the few pixels of misregistration between the aerial photo and the map. For speed, training
draws the patches as k×k grids at 4 px spacing (one crop of 28 + 4(k − 1) px, ``data.crop_px``)
that the network classifies in one pass with shared computation: 81 patches for about the
cost of 5 separate ones at the default 60 px.

The network (:class:`TerrainNet`) uses only unpadded convolutions and pooling, so its receptive
field is exactly the 28×28 patch and the same weights classify one patch (28×28 in, 1×1 out) or a
whole camera crop at once (S×S in, S/4×S/4 out): cell (a, b) holds the class probabilities of the
patch centred on input pixel ((b + 0.5)·4, (a + 0.5)·4) (docs/model_format.md). For that, the
dense mode zero-pads the normalised input by 12 px, i.e. pixels outside the crop count as the
mean aerial colour: the outermost 3 cells of each border see partly padding.

Beside the classifier: the decoding of map colours into classes (classes) and the terrain map of
an area that the node's ``--measurement brief|terrain-counts|object-counts`` reads (terrain_map).
"""
