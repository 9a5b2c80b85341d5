"""Georeferenced map rasters: a GeoTIFF, or any image GDAL reads with a world file beside it.

Read through rasterio (GDAL), so the georeference comes from the file as GIS tools write it:
GeoTIFF tags, or a world file (``.jgw``, ``.pgw``, ``.tfw``, ``.wld``) plus ``--crs`` when nothing
records the CRS. aerloc's grids are north-up with square pixels, so rotated or sheared rasters
are refused rather than resampled silently.

Grids, particles and odometry are in metres. A raster in any other CRS (geographic degrees, a
projection in feet) is reprojected with rasterio.warp (PROJ) to the UTM zone of its centre, at
the ground size of its pixels, bilinearly; a raster whose coordinates its CRS cannot describe
(UTM numbers labelled EPSG:4326) is refused.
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
    reprojected_from: str = ""  # the file's CRS when it was not metric and was reprojected to ``crs``

    @property
    def size_m(self) -> tuple[float, float]:
        return self.transform.extent_m(self.image.shape)


def raster_tensor(image: np.ndarray, transform: GeoTransform, factor: int = 1,
                  dtype: torch.dtype = torch.float32) -> tuple[torch.Tensor, GeoTransform]:
    """An H×W×3 uint8 image as a C×H×W tensor of 0–255 values, box-downsampled by ``factor``.
    ``torch.uint8`` at factor 1 is a view of ``image``, no copy: a 1,000 km² mosaic at full
    resolution is 3.7 GB as bytes and 14.8 GB as floats."""
    if factor > 1:
        image = np.asarray(Image.fromarray(image).reduce(factor))
    with warnings.catch_warnings():  # a read-only image: the tensor is only ever read
        warnings.filterwarnings("ignore", "The given NumPy array is not writable")
        tensor = torch.from_numpy(image).permute(2, 0, 1)
    return tensor.to(dtype), transform.downsampled(factor)


def parse_crs(text: str):
    """``text`` as a rasterio CRS; ValueError naming it when PROJ does not know it."""
    from rasterio.crs import CRS
    from rasterio.errors import CRSError

    try:
        return CRS.from_user_input(text)
    except CRSError as error:
        raise ValueError(f"CRS {text!r} is not one PROJ knows ({error})") from None


def is_metric(crs) -> bool:
    return crs.is_projected and crs.linear_units_factor[1] == 1.0


def utm_zone(longitude: float, latitude: float) -> str:
    """The WGS 84 UTM zone of a point, as an EPSG code."""
    zone = min(60, int((longitude + 180) // 6) + 1)
    return f"EPSG:{(32600 if latitude >= 0 else 32700) + zone}"


def check_coordinates(path: Path, crs, bounds: tuple[float, float, float, float]) -> None:
    """Refuses a raster whose corners have no latitude/longitude in ``crs``, or one that does not
    map back within a pixel: its CRS does not describe its coordinates."""
    from rasterio.errors import CRSError
    from rasterio.warp import transform

    left, bottom, right, top = bounds
    xs, ys = [left, right, left, right], [bottom, bottom, top, top]
    try:
        lon, lat = transform(crs, "EPSG:4326", xs, ys)
        back_x, back_y = transform("EPSG:4326", crs, lon, lat)
    except CRSError as error:
        raise ValueError(f"{path}: its corners cannot be located in {crs} ({error})") from None
    lon, lat, back_x, back_y = map(np.asarray, (lon, lat, back_x, back_y))
    tolerance = max(abs(right - left), abs(top - bottom)) * 1e-6
    if not (np.isfinite(lat).all() and np.isfinite(lon).all() and (np.abs(lat) <= 90).all()
            and (np.abs(lon) <= 180).all() and np.allclose(back_x, xs, atol=tolerance)
            and np.allclose(back_y, ys, atol=tolerance)):
        raise ValueError(f"{path}: its bounds {tuple(round(v, 6) for v in bounds)} are not coordinates in {crs} "
                         f"(wrong --crs?)")


def reproject_to_utm(image: np.ndarray, transform, crs) -> tuple[np.ndarray, GeoTransform, str]:
    """``image`` (north-up, in ``crs``) resampled to the UTM zone of its centre, square pixels of
    the ground size of the source's (the mean of its two sides at the centre)."""
    from rasterio.enums import Resampling
    from rasterio.warp import calculate_default_transform, reproject
    from rasterio.warp import transform as transform_points

    height, width = image.shape[:2]
    left, top = transform.c, transform.f
    right, bottom = left + width * transform.a, top + height * transform.e
    (lon,), (lat,) = transform_points(crs, "EPSG:4326", [(left + right) / 2], [(top + bottom) / 2])
    target = utm_zone(lon, lat)
    # The source pixel's ground size: its two sides measured in the target zone at the centre.
    cx, cy = width // 2, height // 2
    corners_x = [transform.c + cx * transform.a, transform.c + (cx + 1) * transform.a, transform.c + cx * transform.a]
    corners_y = [transform.f + cy * transform.e, transform.f + cy * transform.e, transform.f + (cy + 1) * transform.e]
    px, py = (np.asarray(v) for v in transform_points(crs, target, corners_x, corners_y))
    gsd = float((np.hypot(px[1] - px[0], py[1] - py[0]) + np.hypot(px[2] - px[0], py[2] - py[0])) / 2)
    dst_transform, dst_width, dst_height = calculate_default_transform(
        crs, target, width, height, left, bottom, right, top, resolution=gsd)
    out = np.zeros((3, dst_height, dst_width), np.uint8)  # outside the source: black, as off the map
    reproject(np.moveaxis(image, -1, 0), out, src_transform=transform, src_crs=crs, dst_transform=dst_transform,
              dst_crs=target, resampling=Resampling.bilinear)
    return np.ascontiguousarray(np.moveaxis(out, 0, -1)), GeoTransform(dst_transform.c, dst_transform.f,
                                                                       dst_transform.a), target


def read_map_raster(path: Path | str, crs: str | None = None) -> MapRaster:
    """Read the first three bands of ``path`` as RGB; ``crs`` overrides or supplies the CRS. A
    raster in a CRS that is not projected in metres is reprojected to UTM (see the module)."""
    import rasterio  # imported here: only the grid tool's --map input needs GDAL

    path = Path(path)
    given = parse_crs(crs) if crs else None  # a bad --crs before anything is read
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
            if gt.b != 0 or gt.d != 0 or not gt.a > 0 or not gt.e < 0:
                raise ValueError(f"{path}: only north-up rasters are supported (geotransform {tuple(gt)[:6]})")
            source = given or dataset.crs
            bounds = tuple(dataset.bounds)
            image = np.ascontiguousarray(np.moveaxis(dataset.read([1, 2, 3]), 0, -1))
    except rasterio.errors.RasterioIOError as error:
        raise ValueError(f"{path}: not a raster GDAL can read ({error})") from None
    if not source:
        raise ValueError(f"{path}: the raster does not record its CRS; pass --crs (e.g. EPSG:32618)")
    check_coordinates(path, source, bounds)
    if not is_metric(source):
        image, transform, target = reproject_to_utm(image, gt, source)
        return MapRaster(image, transform, target, reprojected_from=source.to_string())
    if abs(gt.a + gt.e) > 1e-9 * gt.a:
        raise ValueError(f"{path}: only rasters with square pixels are supported (geotransform {tuple(gt)[:6]})")
    return MapRaster(image, GeoTransform(gt.c, gt.f, gt.a), crs or source.to_string())
