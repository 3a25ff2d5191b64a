"""Renderer speed: ms per RGB + depth frame (render + readback) for 256^2- and 512^2-vertex maps.

    python benchmarks/render_speed.py [--sizes 256 512] [--frames 40] [--width 512 --height 512]
                                      [--processes N] [--anisotropy A]

A synthetic terrain (smooth hills, 2 m cells) textured with a 2x-resolution orthophoto, seen by a
512x512 camera either from straight above with the whole map in view (every tile drawn: the worst
case) or obliquely (45 deg pitch, part of the map culled). Median of ``--frames`` frames after two
warm-up frames, poses varying slightly per frame. ``--processes N`` also measures frames/s of N
independent processes (one renderer each, llvmpipe limited to one thread per process), as a data-set
generation run would use them. ``--lod`` lists the ``lod_error_px`` settings to time (0 = every DSM
cell drawn; > 0 = coarser terrain levels where their height error projects below that many pixels).
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._common import machine, print_table  # noqa: E402

RES_M = 2.0


def make_map(n: int):
    """``n x n``-vertex hilly DSM (smooth + detail) and a ``2n x 2n`` textured orthophoto."""
    import cv2

    from uavloc.geometry import LocalFrame
    from uavloc.map import GeoMap

    rng = np.random.default_rng(n)
    dsm = np.zeros((n, n))
    for k in (4, 16, 64):
        dsm += cv2.resize(rng.normal(size=(k, k)), (n, n), interpolation=cv2.INTER_CUBIC) * 120.0 / k
    ortho = np.zeros((2 * n, 2 * n, 3))
    for k in (8, 64, 512):
        ortho += (
            cv2.resize(rng.uniform(0, 255, (k, k, 3)), (2 * n, 2 * n), interpolation=cv2.INTER_LINEAR) / 3
        )
    half = (n - 1) * RES_M / 2
    return GeoMap.from_arrays(
        LocalFrame.from_deg(47.0, 8.0, 500.0), dsm, -half, half, RES_M, ortho.astype(np.uint8)
    )


def poses(n: int, view: str, frames: int) -> list[np.ndarray]:
    """Per-frame ``T_cw``: ``'nadir'`` sees the whole map, ``'oblique'`` looks 45 deg down from 300 m."""
    half = (n - 1) * RES_M / 2
    out = []
    for i in range(frames):
        a = 2 * np.pi * i / max(frames, 1)
        if view == "nadir":
            c = np.array([2 * np.cos(a), 2 * np.sin(a), 1.05 * half / np.tan(np.radians(35)) + 60])
            target = c - [0, -1e-3, c[2]]
        else:
            c = np.array([0.3 * half * np.cos(a), 0.3 * half * np.sin(a), 300.0])
            target = c + [300 * np.sin(a), -300 * np.cos(a), -300.0]
        out.append(_look_at(c, target))
    return out


def _look_at(c, t, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    z = (t - c) / np.linalg.norm(t - c)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, -R @ c
    return T


def camera(width: int, height: int):
    from uavloc.geometry import PinholeCamera

    f = 0.5 * width / np.tan(np.radians(35))  # 70 deg horizontal field of view
    return PinholeCamera(width, height, f, f, (width - 1) / 2, (height - 1) / 2)


def time_frames(renderer, scene, cam, Ts, ids=False) -> list[float]:
    for T in Ts[:2]:
        renderer.render(scene, cam, T, ids=ids)
    ms = []
    for T in Ts:
        t0 = time.perf_counter()
        renderer.render(scene, cam, T, ids=ids)
        ms.append((time.perf_counter() - t0) * 1000)
    return ms


def _worker(args) -> int:
    n, width, height, frames, anisotropy, lod = args
    os.environ["LP_NUM_THREADS"] = "1"  # one rasteriser thread per process: processes fill the cores
    from uavloc.render import Renderer, Scene

    scene = Scene.from_geomap(make_map(n))
    cam = camera(width, height)
    with Renderer(width, height, anisotropy=anisotropy, lod_error_px=lod) as r:
        for T in poses(n, "oblique", frames):
            r.render(scene, cam, T)
    return frames


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[256, 512])
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--width", type=int, default=512)
    ap.add_argument("--height", type=int, default=512)
    ap.add_argument("--tile-cells", type=int, default=128)
    ap.add_argument("--anisotropy", type=float, default=None, help="default: the renderer's (1 on llvmpipe)")
    ap.add_argument(
        "--lod",
        type=float,
        nargs="+",
        default=[0.0, 0.5, 1.0],
        help="lod_error_px values (0: full resolution)",
    )
    ap.add_argument("--processes", type=int, default=0, help="also time N processes in parallel (0: skip)")
    args = ap.parse_args()

    from uavloc.render import Renderer, Scene

    cam = camera(args.width, args.height)
    rows = []
    for lod in args.lod:
        with Renderer(args.width, args.height, anisotropy=args.anisotropy, lod_error_px=lod) as r:
            gl = r.gl_renderer
            for n in args.sizes:
                gm = make_map(n)
                t0 = time.perf_counter()
                scene = Scene.from_geomap(gm, tile_cells=args.tile_cells)
                r.load_scene(scene)
                load_ms = (time.perf_counter() - t0) * 1000
                for view in ("nadir", "oblique"):
                    Ts = poses(n, view, args.frames)
                    for ids in (False, True) if lod == 0 else (False,):
                        ms = time_frames(r, scene, cam, Ts, ids)
                        rows.append([f"{n}^2", view, f"{lod:g}", "rgb+depth" + ("+ids" if ids else ""),
                                     f"{np.median(ms):.1f}", f"{np.percentile(ms, 90):.1f}", f"{load_ms:.0f}"])  # fmt: skip
                r.release_scene(scene)
    print(
        f"machine: {machine()}\nGL renderer: {gl}\nLP_NUM_THREADS={os.environ.get('LP_NUM_THREADS', 'default')}"
    )
    print_table(
        f"ms per {args.width}x{args.height} frame (render + readback), median of {args.frames}, "
        f"tiles of {args.tile_cells} cells, anisotropy {args.anisotropy}",
        ["map vertices", "view", "lod_error_px", "outputs", "median ms", "p90 ms", "build+upload ms"],
        rows,
    )
    if args.processes:
        n = args.sizes[0]
        lod = args.lod[-1]
        jobs = [(n, args.width, args.height, args.frames, args.anisotropy, lod)] * args.processes
        ctx = mp.get_context("spawn")
        with ctx.Pool(args.processes) as pool:
            pool.map(
                _worker, [(n, args.width, args.height, 3, args.anisotropy, lod)] * args.processes
            )  # warm import
            t0 = time.perf_counter()
            done = sum(pool.map(_worker, jobs))
            wall = time.perf_counter() - t0
        print_table(
            f"throughput, {args.processes} processes x {args.frames} oblique frames, {n}^2 map, lod_error_px {lod:g} "
            "(includes map build + upload)",
            ["processes", "frames", "wall s", "frames/s"],
            [[args.processes, done, f"{wall:.1f}", f"{done / wall:.1f}"]],
        )


if __name__ == "__main__":
    main()
