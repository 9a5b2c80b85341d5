"""Reader and writer of the descriptor grid file (docs/grid_format.md), and the reference
trilinear interpolation (paper 1, §V.A) that the C++ reader is tested against."""
from __future__ import annotations

import argparse
import math
import struct
import sys
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import onnx

from ..core.atomic import atomic_path

MAGIC = b"AERLGRID"
VERSION = 1
HEADER_BYTES = 512
DTYPES = {1: np.dtype("<f4"), 2: np.dtype("<f2"), 3: np.dtype("i1"), 4: np.dtype("u1")}  # int4: a byte per pair
BITS = {1: 32, 2: 16, 3: 8, 4: 4}  # per component
DTYPE_CODES = {"float32": 1, "float16": 2, "int8": 3, "int4": 4}
INT8_LEVELS = 127  # int8 stores round(v / quant_scale) in [-127, 127], quant_scale = radius / 127
INT4_LEVELS = 7  # int4 stores round(v / quant_scale) in [-7, 7], two a byte, low nibble first
# int4's step in spreads of a component on the sphere (radius / √D): the smallest error on real
# descriptors (docs/grid_accuracy.md, "int4").
INT4_STEP_SPREADS = 0.3


def quantisation_step(dtype: str, radius: float, dim: int) -> float:
    """The value of one stored step of ``dtype`` (0 for the float types), as
    aerloc::nominal_quant_scale."""
    if dtype == "int8":
        return radius / INT8_LEVELS
    if dtype == "int4":
        return INT4_STEP_SPREADS * radius / math.sqrt(dim)
    return 0.0


def data_bytes(code: int, components: int) -> int:
    """Bytes that ``components`` descriptor components take with element type ``code``."""
    return components * BITS[code] // 8


# magic, version, header_bytes, W, H, orientations, dim, dtype, crc32, geotransform[6],
# footprint_m, radius, input_px, reserved, model hash, crs, quant_scale
_HEADER = struct.Struct("<8sIIIIIIII6dddII64s128sd")


class GridFormatError(ValueError):
    """The file is not a valid descriptor grid."""


@dataclass
class DescriptorGrid:
    descriptors: np.ndarray  # H × W × Θ × D, data[j][i][k][d]
    origin: tuple[float, float]  # map-frame (x, y) of node (0, 0), the north-west node
    spacing: float  # metres between nodes
    footprint_m: float
    radius: float
    input_px: int
    crs: str
    model_hash: str = ""

    @property
    def height(self) -> int:
        return self.descriptors.shape[0]

    @property
    def width(self) -> int:
        return self.descriptors.shape[1]

    @property
    def orientations(self) -> int:
        return self.descriptors.shape[2]

    @property
    def dim(self) -> int:
        return self.descriptors.shape[3]

    def node_position(self, i, j):
        """Map-frame position of node (column i, row j)."""
        return self.origin[0] + i * self.spacing, self.origin[1] - j * self.spacing

    def interpolate(self, x: float, y: float, yaw: float) -> np.ndarray | None:
        """Trilinear interpolation among the 8 neighbouring nodes; yaw wraps around.
        None when (x, y) lies outside the node rectangle."""
        fi = (x - self.origin[0]) / self.spacing
        fj = (self.origin[1] - y) / self.spacing
        if not (0 <= fi <= self.width - 1 and 0 <= fj <= self.height - 1):
            return None
        fk = (yaw / (2 * math.pi) * self.orientations) % self.orientations
        # Lower neighbours; on the last row/column the upper neighbour is the node itself.
        i0, j0, k0 = min(int(fi), max(self.width - 2, 0)), min(int(fj), max(self.height - 2, 0)), int(fk) % self.orientations
        i1, j1 = min(i0 + 1, self.width - 1), min(j0 + 1, self.height - 1)
        k1 = (k0 + 1) % self.orientations  # yaw wraps: the last bin interpolates into bin 0
        ti, tj, tk = fi - i0, fj - j0, fk - int(fk)
        value = np.zeros(self.dim)
        for j, wj in ((j0, 1 - tj), (j1, tj)):
            for i, wi in ((i0, 1 - ti), (i1, ti)):
                for k, wk in ((k0, 1 - tk), (k1, tk)):
                    value += wj * wi * wk * self.descriptors[j, i, k].astype(np.float64)
        return value


def encode(descriptors: np.ndarray, dtype: str, radius: float) -> tuple[bytes, float]:
    """The data bytes of ``descriptors`` (…, D) in ``dtype`` and its quant_scale (0 for the float
    types)."""
    scale = quantisation_step(dtype, radius, descriptors.shape[-1])
    if dtype == "int8":
        quantised = np.clip(np.rint(descriptors / scale), -INT8_LEVELS, INT8_LEVELS).astype(DTYPES[3])
        return np.ascontiguousarray(quantised).tobytes(), scale
    if dtype == "int4":
        if descriptors.shape[-1] % 2:
            raise ValueError(f"int4 needs an even descriptor dimension, not {descriptors.shape[-1]}")
        q = np.clip(np.rint(descriptors / scale), -INT4_LEVELS, INT4_LEVELS).astype(np.int8).reshape(-1, 2)
        nibbles = q.view(np.uint8) & 0x0F  # 4-bit two's complement
        return np.ascontiguousarray(nibbles[:, 0] | (nibbles[:, 1] << 4)).tobytes(), scale
    return np.ascontiguousarray(descriptors, dtype=DTYPES[DTYPE_CODES[dtype]]).tobytes(), 0.0


def decode(data: bytes, code: int, scale: float) -> np.ndarray:
    """The float32 components that ``data`` (element type ``code``) stores, in file order."""
    if code == 4:
        packed = np.frombuffer(data, np.uint8)
        nibbles = np.stack([packed & 0x0F, packed >> 4], axis=1).astype(np.int8).reshape(-1)
        return (np.where(nibbles >= 8, nibbles - 16, nibbles) * np.float32(scale)).astype(np.float32)
    descriptors = np.frombuffer(data, DTYPES[code]).astype(np.float32)
    return descriptors * np.float32(scale) if code == 3 else descriptors


def write_grid(grid: DescriptorGrid, path: Path | str, dtype: str = "float32") -> None:
    """Write atomically (temporary file, then rename)."""
    if dtype not in DTYPE_CODES:
        raise ValueError(f"unknown grid element type {dtype!r} (one of {', '.join(DTYPE_CODES)})")
    code = DTYPE_CODES[dtype]
    data, quant_scale = encode(grid.descriptors, dtype, grid.radius)
    gt = (grid.origin[0], grid.spacing, 0.0, grid.origin[1], 0.0, -grid.spacing)
    header = _HEADER.pack(MAGIC, VERSION, HEADER_BYTES, grid.width, grid.height, grid.orientations,
                          grid.dim, code, zlib.crc32(data), *gt, grid.footprint_m, grid.radius,
                          grid.input_px, 0, grid.model_hash.encode(), grid.crs.encode(), quant_scale)
    path = Path(path)
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        f.write(header.ljust(HEADER_BYTES, b"\0"))
        f.write(data)


def read_grid(path: Path | str) -> DescriptorGrid:
    path = Path(path)
    raw = path.read_bytes()
    if len(raw) < HEADER_BYTES:
        raise GridFormatError(f"{path}: file too short for a grid header ({len(raw)} bytes)")
    (magic, version, header_bytes, width, height, orientations, dim, code, crc, *rest) = \
        _HEADER.unpack_from(raw)
    gt, (footprint, radius, input_px, _, model_hash, crs, quant_scale) = rest[:6], rest[6:]
    if magic != MAGIC:
        raise GridFormatError(f"{path}: not a descriptor grid (bad magic {magic!r})")
    if version != VERSION or header_bytes != HEADER_BYTES:
        raise GridFormatError(f"{path}: unsupported grid version {version} / header size {header_bytes}")
    if code not in DTYPES:
        raise GridFormatError(f"{path}: unknown element type code {code}")
    if min(width, height, orientations, dim) < 1:
        raise GridFormatError(f"{path}: empty grid dimensions {width}×{height}×{orientations}×{dim}")
    if code == 4 and dim % 2:
        raise GridFormatError(f"{path}: int4 data needs an even D (two components a byte), got D={dim}")
    if gt[2] != 0 or gt[4] != 0 or not gt[1] > 0 or gt[1] != -gt[5]:
        raise GridFormatError(f"{path}: geotransform {gt} is not north-up with square spacing")
    expected = HEADER_BYTES + data_bytes(code, width * height * orientations * dim)
    if len(raw) != expected:
        raise GridFormatError(f"{path}: size {len(raw)} bytes, header says {expected}")
    data = raw[HEADER_BYTES:]
    if zlib.crc32(data) != crc:
        raise GridFormatError(f"{path}: checksum mismatch, the data is corrupt")
    if code in (3, 4) and not (math.isfinite(quant_scale) and quant_scale > 0):
        raise GridFormatError(f"{path}: quantised grid with invalid quant_scale {quant_scale}")
    descriptors = decode(data, code, quant_scale)
    return DescriptorGrid(descriptors.reshape(height, width, orientations, dim), (gt[0], gt[3]), gt[1],
                          footprint, radius, input_px, crs.rstrip(b"\0").decode(),
                          model_hash.rstrip(b"\0").decode())


def check_models(grid: DescriptorGrid, path: Path | str, models: Path | str) -> None:
    """Refuse a grid that the exported models in ``models`` cannot use: another embedding
    dimension or footprint, or descriptors made by another map model (docs/model_format.md)."""
    image_model = Path(models) / "image.onnx"
    if not image_model.is_file():
        raise FileNotFoundError(f"no image model: {image_model}")
    metadata = {p.key: p.value for p in onnx.load(str(image_model), load_external_data=False).metadata_props}
    dim = metadata.get("aerloc.embedding_dim")
    if dim is not None and int(dim) != grid.dim:
        raise GridFormatError(f"{path}: descriptors of dimension {grid.dim}, the model's are {dim}")
    footprint = metadata.get("aerloc.footprint_m")
    if footprint is not None and not math.isclose(float(footprint), grid.footprint_m, rel_tol=1e-6):
        raise GridFormatError(f"{path}: made for a {grid.footprint_m:g} m footprint, the model's is {footprint} m")
    expected = metadata.get("aerloc.map_model_sha256")
    if expected and grid.model_hash and expected != grid.model_hash:
        raise GridFormatError(f"{path}: made by another map model (sha256 {grid.model_hash[:12]}…, the models in "
                              f"{models} expect {expected[:12]}…); rerun python -m train.grid")


def main(argv=None) -> int:
    """``python -m train.gridfile GRID [--models DIR] [--dtype T --out FILE]``: validate a grid and
    describe it; with --dtype, also write it re-encoded as T."""
    parser = argparse.ArgumentParser(description="Validate a descriptor grid file and print its header.")
    parser.add_argument("grid", type=Path)
    parser.add_argument("--models", type=Path, help="also check it against these exported models")
    parser.add_argument("--dtype", choices=tuple(DTYPE_CODES),
                        help="write the grid re-encoded with this element type to --out (e.g. int4: half of "
                             "int8's bytes), without running the map branch again; it starts from the values the "
                             "file stores (for an int8 file, within 0.13 of the map branch's)")
    parser.add_argument("--out", type=Path, help="where --dtype writes (atomically; never GRID itself)")
    args = parser.parse_args(argv)
    if (args.dtype is None) != (args.out is None):
        parser.error("--dtype and --out go together")
    if args.out is not None and args.out.resolve() == args.grid.resolve():
        parser.error(f"--out {args.out} is the input grid; write the re-encoded grid elsewhere")
    try:
        grid = read_grid(args.grid)
        if args.models:
            check_models(grid, args.grid, args.models)
        if args.dtype:
            write_grid(grid, args.out, args.dtype)
    except (OSError, ValueError) as error:  # GridFormatError is a ValueError
        print(f"train.gridfile: {error}", file=sys.stderr)
        return 1
    width_m, height_m = (grid.width - 1) * grid.spacing, (grid.height - 1) * grid.spacing
    print(f"{args.grid}: {grid.width}×{grid.height} nodes × {grid.orientations} orientations × {grid.dim}, "
          f"spacing {grid.spacing:g} m ({width_m / 1e3:.2f} km × {height_m / 1e3:.2f} km), {grid.crs}, "
          f"origin ({grid.origin[0]:.1f}, {grid.origin[1]:.1f}), footprint {grid.footprint_m:g} m, "
          f"map model {grid.model_hash[:12] or 'unknown'}")
    if args.dtype:
        print(f"{args.out}: re-encoded as {args.dtype}, {args.out.stat().st_size / 1e6:.2f} MB")
    return 0
