"""aerloc's Python side: train the image/map embedding and the second paper's networks, export
them, build areas and descriptor grids, simulate flights and evaluate the localiser.

Layout, by concern (each subpackage's docstring says more; DEVELOPERS.md "Shape" has the same
table):

    core/        config, atomic (every file writer), geometry, raster, interrupt (signals)
    embedding/   paper 1 §IV: data, photometric, model, efficientnet, loss, task, export
    training/    every network: task (interface, registry), distributed, trainer, onnx_io,
                 bench_throughput
    grid/        paper 1 §V.A: format (the .bin file), build, distributed (Dask tasks), accuracy
    terrain/     paper 2: classes (map colour decoding), patches, network, task, export,
                 terrain_map (the .tmap file)
    detection/   paper 2: network, metrics, labels, data, task, export, statistics
    sim/         area, appearance, simulate
    runtime/     messages (LCM), node (launcher), mavlink (pose → MAVLink), bridge
    view/        the live view: flight (what the page draws), sources (LCM, logs), server (HTTP/SSE),
                 page/ (the browser side), screenshot (headless Chromium)
    evaluation/  metrics, evaluate (recall and the evaluate command), comparison, calibrate, demo,
                 flights/ (plan, worker, summary, tables, figures, command)

Dependencies point down this list's concerns, never back: core imports nothing else of train;
the task modules (embedding, terrain, detection) build on core and training; training finds them
through its registry (training.task.TASK_MODULES) at run time. tests/python/train/test_layout.py
checks that no module exceeds 400 lines and that the imports have no cycle.

Commands: ``python -m train.<command>`` runs a thin entry that imports the command's ``main``
from the module that implements it and runs it (through core.interrupt.run_main where the
command reports interruption in one line). The entry is ``train/<command>.py``, or
``train/<command>/__main__.py`` where the command names a subpackage (``train.grid``). Each
entry's docstring names its implementation; that module's docstring documents the command.
"""
