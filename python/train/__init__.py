"""aerloc's Python side: train the image/map embedding, export it, build areas and descriptor
grids, simulate flights and evaluate the localiser. Tools run as ``python -m train.<tool>``."""
