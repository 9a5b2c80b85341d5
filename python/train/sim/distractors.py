"""A large map around a flight area: the area's tiles where they are, map-only distractors around.

Issue 18 item 5's 1,000 km² map. The aircraft flies the flight area (its own spec, aerial and map);
the node's grid covers this larger map, whose other tiles are val tiles the flight area does not
use and val tiles mirrored (area.REFLECTIONS), laid in a seeded order: ground that looks like the
city but is no real neighbour of anything, so that global localisation must tell the flight area
apart from 6× its size of plausible map.

    python -m train.sim.distractors --spec python/train/configs/areas/large/val_large.yaml --name val_1000 \\
        --columns 70 --rows 49 --at 22 14 --seed 8 --out python/train/configs/areas/large/val_1000.yaml
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import yaml

from ..core.atomic import write_text
from ..core.config import REPO_ROOT
from .area import REFLECTIONS, TILE_PX, check_spec, parse_tile, pick_tiles


def surround(spec: dict, name: str, columns: int, rows: int, at: tuple[int, int], seed: int, available: int,
             exclude: list[str]) -> dict:
    """An area spec of ``columns`` × ``rows`` tiles with ``spec``'s tiles as a block whose top-left
    tile is column, row = ``at``, georeferenced so that the block lies where ``spec`` puts it.
    The other places take, in a seeded order, val/1…``available`` tiles that neither ``spec`` nor
    ``exclude`` names, as they are or mirrored, and every spec tile mirrored."""
    check_spec(spec)
    inner = spec["columns"]
    inner_rows = len(spec["tiles"]) // inner
    col0, row0 = at
    if col0 < 0 or row0 < 0 or col0 + inner > columns or row0 + inner_rows > rows:
        raise ValueError(f"a {inner}×{inner_rows} block at {col0},{row0} does not fit {columns}×{rows} tiles")
    used = {parse_tile(tile)[0] for tile in spec["tiles"]}
    pool = pick_tiles("val", available, seed, exclude, 0, available - len(set(exclude)))
    candidates = [tile for tile in pool if tile not in used]
    candidates += [f"{tile}:{reflection}" for reflection in REFLECTIONS for tile in pool]
    needed = columns * rows - len(spec["tiles"])
    if needed > len(candidates):
        raise ValueError(f"{needed} distractor tiles needed, {len(candidates)} available")
    order = np.random.default_rng(seed).permutation(len(candidates))[:needed]
    distractors = iter(candidates[i] for i in order)
    tiles = []
    for row in range(rows):
        for col in range(columns):
            inside = col0 <= col < col0 + inner and row0 <= row < row0 + inner_rows
            tiles.append(spec["tiles"][(row - row0) * inner + col - col0] if inside else next(distractors))
    tile_m = TILE_PX * spec["gsd"]
    x0, y0 = spec["origin"]
    return {
        "name": name,
        "flight_area": {"name": spec["name"], "column": col0, "row": row0},
        "columns": columns,
        "crs": spec["crs"],
        "origin": [x0 - col0 * tile_m, y0 + row0 * tile_m],
        "gsd": spec["gsd"],
        **{key: spec[key] for key in ("aerial_quality", "map_quality") if key in spec},
        "tiles": tiles,
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--spec", required=True, type=Path, help="the flight area's spec (python/train/configs/areas)")
    parser.add_argument("--name", required=True, help="the large map's area name")
    parser.add_argument("--columns", required=True, type=int)
    parser.add_argument("--rows", required=True, type=int)
    parser.add_argument("--at", required=True, type=int, nargs=2, metavar=("COLUMN", "ROW"),
                        help="where the flight area's top-left tile goes")
    parser.add_argument("--seed", required=True, type=int)
    parser.add_argument("--available", type=int, default=700, help="val/1…N.jpg (default 700)")
    parser.add_argument("--out", required=True, type=Path)
    args = parser.parse_args(argv)
    try:
        spec = yaml.safe_load(args.spec.read_text())
        check_spec(spec)
        exclude_spec = spec.get("selection", {}).get("exclude")
        # The tiles the flight area's selection left out (the demo's) stay out of the distractors too.
        exclude = yaml.safe_load((REPO_ROOT / exclude_spec).read_text())["tiles"] \
            if exclude_spec else []
        large = surround(spec, args.name, args.columns, args.rows, tuple(args.at), args.seed, args.available, exclude)
        size_km2 = args.columns * args.rows * (TILE_PX * spec["gsd"] / 1000) ** 2
        command = " ".join(["python -m train.sim.distractors", *(argv if argv is not None else sys.argv[1:])])
        header = (f"# {args.columns} × {args.rows} tiles, {size_km2:.0f} km² at {spec['gsd']} m/px (issue 18 item 5):\n"
                  f"# {spec['name']}'s tiles at column {args.at[0]}, row {args.at[1]}, map-only distractors around\n"
                  f"# (train.sim.distractors). Written by:\n#   {command}\n")
        write_text(args.out, header + yaml.safe_dump(large, sort_keys=False, width=120))
    except (OSError, ValueError, KeyError, TypeError, yaml.YAMLError) as error:
        print(f"train.sim.distractors: {error}", file=sys.stderr)
        return 1
    print(f"{args.out}: {len(large['tiles'])} tiles, {size_km2:.0f} km²")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
