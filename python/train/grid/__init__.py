"""Paper 1 §V.A: the descriptor grid. Its file format (format, docs/grid_format.md), its
computation from a map raster (build; ``python -m train.grid`` runs it through __main__) and
the accuracy of its interpolation (accuracy)."""
