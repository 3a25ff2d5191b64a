"""Render the real NodeODM survey at its 18 real cameras: depth check table + a contact sheet PNG.

    python benchmarks/render_nodeodm.py [--out /tmp/uavloc_nodeodm.png] [--width 400]

For every camera: the camera's height above the DSM straight below it, the rendered depth at the
pixel nearest the principal point, and the depth of the same pixel's ray cast through the DSM in
numpy (independent of GL). Writes the rendered RGB views (and the orthophoto) as one PNG to look at.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._common import machine, print_table  # noqa: E402
from tests.uavloc.render.test_nodeodm import ray_dsm_depth  # noqa: E402
from uavloc.map import load_geotiff_map, read_opensfm_shots  # noqa: E402
from uavloc.render import Renderer, Scene  # noqa: E402

DATA = ROOT.parent / "shared" / "data" / "nodeodm_brighton"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="/tmp/uavloc_nodeodm.png")
    ap.add_argument("--width", type=int, default=400)
    args = ap.parse_args()
    gm = load_geotiff_map(DATA / "dsm.tif", DATA / "odm_orthophoto.tif")
    shots = read_opensfm_shots(DATA / "shots.geojson", gm.frame, DATA / "cameras.json")
    scene = Scene.from_geomap(gm, tile_cells=64)
    rows, tiles = [], []
    with Renderer(args.width, args.width) as r:
        for s in shots:
            cam = s.camera.scaled(args.width / s.camera.width)
            out = r.render(scene, cam, s.T_cw, near=0.5, far=500.0)
            c = -s.T_cw[:3, :3].T @ s.T_cw[:3, 3]
            px = np.array([[round(cam.cx), round(cam.cy)]], float)
            ray = ray_dsm_depth(gm, s.T_cw, cam.pixel_to_normalized(px))[0]
            got = float(out.depth[int(px[0, 1]), int(px[0, 0])])
            tilt = np.degrees(np.arccos(-s.T_cw[2, 2]))
            above = c[2] - float(gm.height_at(c[0], c[1]))
            rows.append([s.name, f"{tilt:.2f}", f"{above:.3f}", f"{got:.3f}" if got else "nodata",
                         f"{ray:.3f}" if np.isfinite(ray) else "nodata",
                         f"{abs(got - ray) * 1000:.1f}" if got and np.isfinite(ray) else "-"])  # fmt: skip
            im = out.rgb.copy()
            cv2.putText(im, s.name[4:8], (4, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 0), 1)
            tiles.append(im)
        renderer_name = r.gl_renderer
    print(f"machine: {machine()}\nGL: {renderer_name}")
    print_table(
        f"NodeODM Brighton, {len(shots)} real cameras, DSM {gm.shape} at {gm.resolution_m[0]:.3f} m",
        ["shot", "tilt deg", "cam above DSM (m)", "rendered depth (m)", "ray-cast depth (m)", "|diff| mm"],
        rows,
    )
    cols = 6
    h, w = tiles[0].shape[:2]
    blank = np.zeros_like(tiles[0])
    grid = [
        tiles[i : i + cols] + [blank] * (cols - len(tiles[i : i + cols])) for i in range(0, len(tiles), cols)
    ]
    sheet = np.vstack([np.hstack(g) for g in grid])
    ortho = cv2.resize(gm.ortho, (sheet.shape[0] * gm.ortho.shape[1] // gm.ortho.shape[0], sheet.shape[0]))
    cv2.imwrite(args.out, np.hstack([sheet, ortho])[..., ::-1])
    print(f"\ncontact sheet: {args.out} (renders at {w}x{h}, then the orthophoto north-up)")


if __name__ == "__main__":
    main()
