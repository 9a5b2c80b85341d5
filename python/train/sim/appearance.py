"""Appearance-change variants of an area's aerial imagery (issue 6), standing in for the paper's
imagery of several years (paper 1, §VI: Bristol flown with images of three years).

A variant is a list of operations applied in order to the aerial mosaic only; the map, and so
the descriptor grid, stay as they are. Every operation is deterministic (the haze field is drawn
from its own seed), so a variant of an area is the same image every time.

    python -m train.appearance --area DIR --variant haze --out DIR_HAZE   # a variant as an area
    python -m train.appearance --list                                      # the named variants

Named variants (:data:`VARIANTS`; an eval config may define its own from the same operations):

| name | operations | stands in for |
|---|---|---|
| colour | per-channel gains R 1.15, G 1.0, B 0.8, saturation 0.6 | another camera / season's white balance |
| bright | gain 1.3, offset +25 | over-exposure, low sun on bright roofs |
| dark | gain 0.6, offset −10 | under-exposure, evening |
| contrast | contrast 0.5 about the mean | flat light, overcast |
| haze | airlight (215, 220, 228), transmission 0.55–0.8 varying over ~1 km | haze / thin cloud |
| blur | Gaussian, σ = 2.5 px (2.25 m) | defocus, motion blur, a coarser sensor |
| jpeg | JPEG re-compression at quality 8 | heavy compression of the imagery |
| years | colour, contrast 0.7, haze (0.6–0.85), JPEG 30 | several changes at once |
"""
from __future__ import annotations

import argparse
import io
import shutil
import sys
from pathlib import Path

import numpy as np
import yaml
from PIL import Image, ImageFilter

from ..core.atomic import atomic_path, write_text
from .area import load_area

VARIANTS: dict[str, list[dict]] = {
    "colour": [{"op": "colour", "gains": [1.15, 1.0, 0.8], "saturation": 0.6}],
    "bright": [{"op": "brightness", "gain": 1.3, "offset": 25}],
    "dark": [{"op": "brightness", "gain": 0.6, "offset": -10}],
    "contrast": [{"op": "contrast", "factor": 0.5}],
    "haze": [{"op": "haze", "airlight": [215, 220, 228], "transmission": [0.55, 0.8], "scale_m": 1000, "seed": 0}],
    "blur": [{"op": "blur", "sigma_px": 2.5}],
    "jpeg": [{"op": "jpeg", "quality": 8}],
    "years": [{"op": "colour", "gains": [1.1, 1.0, 0.85], "saturation": 0.7},
              {"op": "contrast", "factor": 0.7},
              {"op": "haze", "airlight": [215, 220, 228], "transmission": [0.6, 0.85], "scale_m": 1000, "seed": 1},
              {"op": "jpeg", "quality": 30}],
}


def _colour(image: np.ndarray, gains=(1.0, 1.0, 1.0), saturation: float = 1.0) -> np.ndarray:
    out = image.astype(np.float32) * np.asarray(gains, np.float32)
    grey = out @ np.array([0.299, 0.587, 0.114], np.float32)
    return grey[..., None] + saturation * (out - grey[..., None])


def _brightness(image: np.ndarray, gain: float = 1.0, offset: float = 0.0) -> np.ndarray:
    return image.astype(np.float32) * gain + offset


def _contrast(image: np.ndarray, factor: float = 1.0) -> np.ndarray:
    out = image.astype(np.float32)
    return out.mean() + factor * (out - out.mean())


def _haze(image: np.ndarray, airlight=(215, 220, 228), transmission=(0.5, 0.8), scale_m: float = 1000.0,
          seed: int = 0, gsd: float = 0.9) -> np.ndarray:
    """I·t + A·(1 − t), t a smooth random field in [lo, hi] varying over about ``scale_m``."""
    height, width = image.shape[:2]
    cell = max(1, int(round(scale_m / gsd)))
    coarse = np.random.default_rng(seed).random((height // cell + 2, width // cell + 2)).astype(np.float32)
    field = np.asarray(Image.fromarray(coarse).resize(((width // cell + 2) * cell, (height // cell + 2) * cell),
                                                      Image.BICUBIC))[:height, :width]
    field = np.clip(field, 0, 1)
    lo, hi = transmission
    t = (lo + (hi - lo) * field)[..., None]
    return image.astype(np.float32) * t + np.asarray(airlight, np.float32) * (1 - t)


def _blur(image: np.ndarray, sigma_px: float = 1.0) -> np.ndarray:
    return np.asarray(Image.fromarray(image).filter(ImageFilter.GaussianBlur(sigma_px)))


def _jpeg(image: np.ndarray, quality: int = 20) -> np.ndarray:
    buffer = io.BytesIO()
    Image.fromarray(image).save(buffer, format="JPEG", quality=int(quality))
    return np.asarray(Image.open(io.BytesIO(buffer.getvalue())).convert("RGB"))


OPERATIONS = {"colour": _colour, "brightness": _brightness, "contrast": _contrast, "haze": _haze,
              "blur": _blur, "jpeg": _jpeg}


def resolve(variant) -> list[dict]:
    """A variant given by name (VARIANTS) or as a list of operations → the list of operations."""
    if variant is None or variant == "none" or variant == []:
        return []
    if isinstance(variant, str):
        if variant not in VARIANTS:
            raise ValueError(f"unknown appearance variant {variant!r} (known: none, {', '.join(VARIANTS)})")
        return VARIANTS[variant]
    if not isinstance(variant, list) or not all(isinstance(op, dict) and "op" in op for op in variant):
        raise ValueError(f"an appearance variant is a name or a list of {{op: ...}} mappings, not {variant!r}")
    for op in variant:
        if op["op"] not in OPERATIONS:
            raise ValueError(f"unknown appearance operation {op['op']!r} (known: {', '.join(OPERATIONS)})")
    return variant


def apply_variant(aerial: np.ndarray, variant, gsd: float = 0.9) -> np.ndarray:
    """The H×W×3 uint8 aerial image under ``variant`` (a name or a list of operations)."""
    image = aerial
    for op in resolve(variant):
        params = {key: value for key, value in op.items() if key != "op"}
        if op["op"] == "haze":
            params.setdefault("gsd", gsd)
        try:
            result = OPERATIONS[op["op"]](image, **params)
        except TypeError as error:
            raise ValueError(f"appearance operation {op['op']}: {error}") from None
        image = np.clip(np.rint(result), 0, 255).astype(np.uint8) if result.dtype != np.uint8 else result
    return image


def write_variant_area(area_dir: Path, variant, out: Path, name: str | None = None) -> None:
    """A copy of the area in ``area_dir`` whose aerial mosaic is under ``variant`` (map unchanged)."""
    area = load_area(area_dir)
    description = yaml.safe_load((area_dir / "area.yaml").read_text())
    aerial = apply_variant(area.aerial, variant, area.transform.gsd)
    out.mkdir(parents=True, exist_ok=True)
    with atomic_path(out / "aerial.png") as tmp:
        Image.fromarray(aerial).save(tmp, format="PNG")  # lossless: the variant's own artefacts only
    if (out / description["map"]).resolve() != (area_dir / description["map"]).resolve():
        with atomic_path(out / description["map"]) as tmp:
            shutil.copyfile(area_dir / description["map"], tmp)
    description.update(aerial="aerial.png", appearance={"variant": name or str(variant), "operations": resolve(variant),
                                                         "base": str(area_dir)})
    write_text(out / "area.yaml", yaml.safe_dump(description, sort_keys=False))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--area", type=Path, help="area directory (area.yaml, aerial and map mosaics)")
    parser.add_argument("--variant", help=f"one of: {', '.join(VARIANTS)}")
    parser.add_argument("--out", type=Path, help="directory of the variant area")
    parser.add_argument("--list", action="store_true", help="print the named variants and exit")
    args = parser.parse_args(argv)
    if args.list:
        print(yaml.safe_dump(VARIANTS, sort_keys=False), end="")
        return 0
    try:
        if not (args.area and args.variant and args.out):
            raise ValueError("--area, --variant and --out are required (or --list)")
        write_variant_area(args.area, args.variant, args.out, args.variant)
    except (OSError, ValueError, KeyError) as error:
        print(f"train.appearance: {error}", file=sys.stderr)
        return 1
    return 0
