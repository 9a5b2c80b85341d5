"""What every part shares: configuration and paths (config), atomic file writing (atomic),
map-frame geometry and view rendering (geometry), map rasters with their georeference (raster),
and the signal handling of every command (interrupt). Imports nothing else of ``train``."""
