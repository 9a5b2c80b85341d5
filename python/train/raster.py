"""Georeferenced map rasters: a GeoTIFF, or any image GDAL reads with a world file beside it.

Read through rasterio (GDAL), so the georeference comes from the file as GIS tools write it:
GeoTIFF tags, or a world file (``.jgw``, ``.pgw``, ``.tfw``, ``.wld``) plus ``--crs`` when nothing
records the CRS. aerloc's grids are north-up with square pixels, so rotated or sheared rasters
are refused rather than resampled silently.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from PIL import Image

from .geometry import GeoTransform


@dataclass
class MapRaster:
    """A north-up RGB map raster and where it lies."""

    image: np.ndarray  # H×W×3 uint8
    transform: GeoTransform
    crs: str

    @property
    def size_m(self) -> tuple[float, float]:
        return self.transform.extent_m(self.image.shape)


def raster_tensor(image: np.ndarray, transform: GeoTransform, factor: int = 1) -> tuple[torch.Tensor, GeoTransform]:
    """An H×W×3 uint8 image as a float C×H×W tensor of 0–255 values, box-downsampled by ``factor``."""
    picture = Image.fromarray(image)
    if factor > 1:
        picture = picture.reduce(factor)
    tensor = torch.from_numpy(np.asarray(picture).copy()).permute(2, 0, 1).float()
    return tensor, transform.downsampled(factor)


def read_map_raster(path: Path | str, crs: str | None = None) -> MapRaster:
    """Read the first three bands of ``path`` as RGB; ``crs`` overrides or supplies the CRS."""
    import rasterio  # imported here: only the grid tool's --map input needs GDAL

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"map raster not found: {path}")
    try:
        with warnings.catch_warnings():
            # A raster without georeference is reported below as a one-line error, not a warning.
            warnings.simplefilter("ignore", rasterio.errors.NotGeoreferencedWarning)
            dataset = rasterio.open(path)
        with dataset:
            if dataset.count < 3:
                raise ValueError(f"{path}: {dataset.count} band(s), an RGB map needs 3")
            if dataset.dtypes[0] != "uint8":
                raise ValueError(f"{path}: {dataset.dtypes[0]} pixels, expected 8-bit RGB")
            gt = dataset.transform
            if dataset.transform.is_identity:
                raise ValueError(f"{path}: no georeference (no GeoTIFF tags and no world file beside it)")
            if gt.b != 0 or gt.d != 0 or not gt.a > 0 or abs(gt.a + gt.e) > 1e-9 * gt.a:
                raise ValueError(f"{path}: only north-up rasters with square pixels are supported "
                                 f"(geotransform {tuple(gt)[:6]})")
            file_crs = dataset.crs.to_string() if dataset.crs else None
            image = np.moveaxis(dataset.read([1, 2, 3]), 0, -1)
    except rasterio.errors.RasterioIOError as error:
        raise ValueError(f"{path}: not a raster GDAL can read ({error})") from None
    crs = crs or file_crs
    if not crs:
        raise ValueError(f"{path}: the raster does not record its CRS; pass --crs (e.g. EPSG:32618)")
    return MapRaster(np.ascontiguousarray(image), GeoTransform(gt.c, gt.f, gt.a), crs)
