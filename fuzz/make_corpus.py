"""Writes the small seed corpus of the fuzz targets (fuzz/corpus/, committed; ~10 files, < 8 kB).

    .venv/bin/python fuzz/make_corpus.py
"""
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "python"))
from train.core.atomic import atomic_path, write_bytes  # noqa: E402
from train.grid.format import DescriptorGrid, write_grid  # noqa: E402
from train.runtime.messages import aerloc  # noqa: E402

CORPUS = Path(__file__).resolve().parent / "corpus"


def grids():
    rng = np.random.default_rng(0)
    for dtype in ("float32", "float16", "int8", "int4"):
        grid = DescriptorGrid(rng.normal(size=(2, 3, 2, 4)).astype(np.float32), origin=(583000.0, 4507000.0),
                              spacing=20.0, footprint_m=115.2, radius=32.0, input_px=64, crs="EPSG:32618",
                              model_hash="ab" * 32)
        write_grid(grid, CORPUS / "grid" / f"{dtype}.bin", dtype)


def image(width, height, encoding, mpp, pixels, utime=1):
    message = aerloc.image_t()
    message.utime, message.width, message.height, message.encoding = utime, width, height, encoding
    message.metres_per_pixel = mpp
    message.data = bytes(pixels)
    message.size = len(message.data)
    return message.encode()


def logs():
    """LCM logs as lcm-logger writes them: a few events, one with an empty payload, and images."""
    import lcm

    out = CORPUS / "lcm_log"
    for name, events in (("three.lcmlog", [("AERLOC_IMAGE", image(4, 4, 0, 0.9, bytes(16))), ("OTHER", b""),
                                           ("AERLOC_POSE", bytes(range(40)))]),
                         ("one.lcmlog", [("A", b"x")])):
        with atomic_path(out / name) as tmp:
            log = lcm.EventLog(str(tmp), "w", overwrite=True)
            for n, (channel, data) in enumerate(events):
                log.write_event(1_700_000_000_000_000 + n, channel, data)
            log.close()


def images():
    rng = np.random.default_rng(1)
    out = CORPUS / "image"
    write_bytes(out / "gray16.bin", image(16, 16, 0, 0.9, rng.integers(0, 256, 256, dtype=np.uint8)))
    write_bytes(out / "rgb8.bin", image(8, 8, 1, 1.8, rng.integers(0, 256, 192, dtype=np.uint8)))
    write_bytes(out / "bgr12x10.bin", image(12, 10, 2, 0.0, rng.integers(0, 256, 360, dtype=np.uint8)))
    write_bytes(out / "grey_uniform.bin", image(16, 16, 0, 0.9, np.full(256, 128, np.uint8)))
    write_bytes(out / "nan_scale.bin", image(4, 4, 0, float("nan"), rng.integers(0, 256, 16, dtype=np.uint8)))


if __name__ == "__main__":
    (CORPUS / "grid").mkdir(parents=True, exist_ok=True)
    (CORPUS / "image").mkdir(parents=True, exist_ok=True)
    (CORPUS / "lcm_log").mkdir(parents=True, exist_ok=True)
    grids()
    images()
    logs()
    print(sorted(str(p.relative_to(CORPUS)) for p in CORPUS.rglob("*") if p.is_file()))
