"""The llvmpipe anisotropic-filter stall behind ``uavloc.render.renderer.default_anisotropy``.

    python benchmarks/render_anisotropy_stall.py \
        [--map data/synth/synthcity6_test/maps/california_like/geomap] [--anisotropy 1 2 8] [--timeout 300]

Renders two near-nadir reference views of the SynthCity-6-like ``california_like`` map (256x192,
500 m up), the last two poses the tracker of ``uavloc evaluate`` asked its render process for
before it stopped at the render timeout (2026-12-15), once per anisotropy setting, each setting in its own process (a stalled draw cannot
be interrupted inside one), and prints the ms per render. A render still running after ``--timeout``
seconds is reported as such and its process killed.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._common import machine, print_table  # noqa: E402

CAMERA = dict(width=256, height=192, fx=221.7025033688163, fy=221.7025033688163, cx=127.5, cy=95.5)
# T_cw (world ENU -> OpenCV camera) of the two recorded references.
POSES = {
    "view A": [
        [-0.6921451766245365, -0.7217441037954868, -0.00452803620085468, 310.86009073509223],
        [-0.7217491566695649, 0.6921543716717946, -0.0006932693515267467, -240.865004994989],
        [0.0036344631183162805, 0.00278826327157519, -0.999989508077845, 506.41718502673064],
        [0.0, 0.0, 0.0, 1.0],
    ],
    "view B": [
        [-0.6930583417074558, -0.7208606983749677, 0.005476178235073803, 311.14500837614577],
        [-0.7208767303246837, 0.6930613898922645, -0.001627733699057115, -240.8873125034484],
        [-0.0026219584478271957, -0.005075763878985142, -0.9999836808443141, 508.99424864349066],
        [0.0, 0.0, 0.0, 1.0],
    ],
}


def _worker(map_dir: str, anisotropy: float, results) -> None:
    from uavloc.geometry import PinholeCamera
    from uavloc.render import Renderer
    from uavloc.render.process import geomap_scene

    scene = geomap_scene(map_dir)
    camera = PinholeCamera(**CAMERA)
    with Renderer(64, 64, anisotropy=anisotropy) as renderer:
        renderer.render(scene, camera, np.array(POSES["view A"]))  # warm-up: upload, shader compile
        for name, T in POSES.items():
            t0 = time.perf_counter()
            renderer.render(scene, camera, np.array(T), near=1.0, far=20000.0)
            results.put((name, (time.perf_counter() - t0) * 1e3))
        results.put(("effective anisotropy", renderer.anisotropy))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--map", default=str(ROOT / "data/synth/synthcity6_test/maps/california_like/geomap"))
    ap.add_argument("--anisotropy", type=float, nargs="+", default=[1.0, 2.0, 8.0])
    ap.add_argument("--timeout", type=float, default=300.0, help="seconds before a stalled render is killed")
    args = ap.parse_args()
    if not Path(args.map, "manifest.json").is_file():
        sys.exit(
            f"{args.map}: not a saved GeoMap; generate the SynthCity-6-like preset first (docs/localization.md)"
        )
    ctx = mp.get_context("spawn")
    rows = []
    for aniso in args.anisotropy:
        results = ctx.Queue()
        proc = ctx.Process(target=_worker, args=(args.map, aniso, results), daemon=True)
        proc.start()
        got: dict[str, float] = {}
        deadline = time.monotonic() + args.timeout
        while (
            len(got) < len(POSES) + 1
            and time.monotonic() < deadline
            and (proc.is_alive() or not results.empty())
        ):
            try:
                name, value = results.get(timeout=1.0)
                got[name] = value
            except Exception:  # queue.Empty: keep waiting until the deadline
                continue
        if proc.is_alive():
            proc.kill()
        proc.join()
        rows.append([aniso, got.get("effective anisotropy", "-"),
                     *[f"{got[n]:.0f}" if n in got else f"> {args.timeout:g} s (killed)" for n in POSES]])  # fmt: skip
    print_table(
        f"ms per 256x192 render of two recorded california_like references ({machine()})",
        ["anisotropy asked", "effective", *POSES],
        rows,
    )


if __name__ == "__main__":
    main()
