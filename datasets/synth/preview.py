"""`python -m datasets.synth preview`: a contact sheet of a flight under every condition + its track on the map.

Given one or more sequence folders, every sibling sequence of the same group (same region, flight
and altitude; ``manifest.group``) joins, one row per condition, ``columns`` evenly spaced frames per
row (target pixels from ``targets.txt`` circled, green when visible, red when occluded). The right
panel is the region's orthophoto with the camera track (coloured by time), the ground points the
optical axis looks at, and the target tracks. The PNG is quantised to 256 colours when it would
exceed ``max_bytes``, so a sheet fits in a README.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from uavloc.errors import DataError
from uavloc.geometry import invert, split_pose
from uavloc.sequence.reader import Sequence

CONDITION_ORDER = ("clean", "sunny", "cloudy", "sunset", "night", "fog", "rain", "snow")


def _siblings(paths: list[Path]) -> list[Path]:
    out: dict[Path, None] = {}
    for p in paths:
        p = Path(p)
        m = (
            json.loads((p / "manifest.json").read_text(encoding="utf-8"))
            if (p / "manifest.json").is_file()
            else {}
        )
        group = m.get("group")
        if group is None:
            out[p] = None
            continue
        for q in sorted(p.parent.iterdir()):
            mq = q / "manifest.json"
            if mq.is_file() and json.loads(mq.read_text(encoding="utf-8")).get("group") == group:
                out[q] = None
    return list(out)


def _ground_points(T_cw: np.ndarray, ground_z: float) -> np.ndarray:
    """Where each camera's optical axis meets the plane z = ground_z (NaN if it looks up)."""
    R_wc, c = split_pose(invert(T_cw))
    d = R_wc[:, :, 2]
    s = (ground_z - c[:, 2]) / np.where(d[:, 2] < -1e-6, d[:, 2], np.nan)
    return c + s[:, None] * d


def write_preview(
    sequences: list[str | Path],
    out: str | Path,
    columns: int = 4,
    thumb: int = 320,
    max_bytes: int = 1_500_000,
) -> Path:
    """Write the sheet PNG for the given sequences (and their siblings); returns its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from PIL import Image

    folders = _siblings([Path(s) for s in sequences])
    seqs = [Sequence.open(f) for f in folders]
    if not seqs:
        raise DataError("preview: no sequences given")
    order = {c: i for i, c in enumerate(CONDITION_ORDER)}
    seqs.sort(key=lambda s: (order.get(s.condition or "", 99), str(s.folder)))
    n = min(len(s) for s in seqs)
    picks = np.linspace(0, n - 1, columns).round().astype(int) if n > 1 else np.zeros(columns, int)
    cam = seqs[0].cameras[0]
    th = int(round(thumb * cam.height / cam.width))
    rows = len(seqs)
    map_w = max(2 * th, int(thumb * 1.5))
    W = columns * thumb + map_w + 40
    H = rows * (th + 22) + 60
    dpi = 100
    fig = plt.figure(figsize=(W / dpi, max(H, map_w + 100) / dpi), dpi=dpi)
    fig.patch.set_facecolor("white")
    H_fig = max(H, map_w + 100)
    m0 = seqs[0].manifest
    fig.text(
        0.005, 1 - 14 / H_fig,
        f"{m0.get('region', '?')}  {m0.get('flight', '')}  {m0.get('altitude_m', '?')} m  "
        f"{cam.width}x{cam.height} px  frames {', '.join(seqs[0].names[i] for i in picks)}",
        fontsize=9, va="top",
    )  # fmt: skip
    for r, s in enumerate(seqs):
        for j, i in enumerate(picks):
            x0 = j * thumb / W
            y0 = 1 - (40 + (r + 1) * (th + 22)) / H_fig
            ax = fig.add_axes([x0, y0, thumb / W, th / H_fig])
            ax.imshow(s.image(int(i)), interpolation="antialiased")
            for t in s.targets(s.names[i]):
                ax.add_patch(
                    plt.Circle(
                        (t.u, t.v),
                        radius=cam.width / 60,
                        fill=False,
                        lw=0.8,
                        color="#3f3" if t.visible else "#f33",
                    )  # fmt: skip
                )
            ax.set_xticks([])
            ax.set_yticks([])
            if j == 0:
                ax.set_ylabel(s.condition or s.folder.name, fontsize=8)
            if r == 0:
                lon, lat, alt, roll, pitch, yaw = s.poses_deg[i]
                ax.set_title(f"{s.names[i]}  {90 - pitch:.0f}\u00b0 below horizon", fontsize=7)
    # the map panel
    ax = fig.add_axes([(columns * thumb + 30) / W, 1 - (60 + map_w) / H_fig, map_w / W, map_w / H_fig])
    _map_panel(ax, seqs[0], plt)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    data = buf.getvalue()
    if len(data) > max_bytes:
        img = (
            Image.open(io.BytesIO(data))
            .convert("RGB")
            .quantize(256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.FLOYDSTEINBERG)
        )
        b2 = io.BytesIO()
        img.save(b2, format="PNG", optimize=True)
        data = b2.getvalue()
    from uavloc.io_atomic import write_bytes_atomic

    write_bytes_atomic(out, data)
    return out


def _map_panel(ax, seq: Sequence, plt) -> None:
    centres = split_pose(invert(seq.T_cw))[1]
    map_rel = seq.manifest.get("map")
    ground = float(np.median(centres[:, 2])) - float(seq.manifest.get("altitude_m", 0))
    if map_rel is not None and (seq.folder / map_rel / "geomap" / "manifest.json").is_file():
        from uavloc.map import GeoMap

        gm = GeoMap.load(seq.folder / map_rel / "geomap")
        step = max(1, gm.ortho.shape[1] // 900)
        ax.imshow(gm.ortho[::step, ::step], extent=gm.extent(), interpolation="antialiased")
        ground = float(np.nanmedian(gm.dsm))
    pts = _ground_points(seq.T_cw, ground)
    tracks = seq.folder / "tracks.txt"
    if tracks.is_file():
        rows = [
            line.split()
            for line in tracks.read_text(encoding="utf-8").splitlines()
            if line and not line.startswith("#")
        ]
        by_id: dict[str, list] = {}
        for r in rows:
            by_id.setdefault(r[1], []).append((float(r[3]), float(r[4])))
        for xy in by_id.values():
            a = np.array(xy)
            ax.plot(a[:, 0], a[:, 1], "-", color="#ff0", lw=0.8, alpha=0.8)
    ax.scatter(
        pts[:, 0], pts[:, 1], c=np.arange(len(pts)), cmap="cool", s=2, alpha=0.5, label="look-at ground point"
    )
    ax.scatter(centres[:, 0], centres[:, 1], c=np.arange(len(centres)), cmap="plasma", s=3, label="camera")
    ax.plot(*centres[0, :2], "w^", ms=7, mec="k")
    lo = np.nanmin(np.concatenate([centres[:, :2], pts[:, :2]]), axis=0) - 150
    hi = np.nanmax(np.concatenate([centres[:, :2], pts[:, :2]]), axis=0) + 150
    span = max(hi - lo)
    mid = (lo + hi) / 2
    ax.set_xlim(mid[0] - span / 2, mid[0] + span / 2)
    ax.set_ylim(mid[1] - span / 2, mid[1] + span / 2)
    ax.set_xlabel("east (m)", fontsize=7)
    ax.set_ylabel("north (m)", fontsize=7)
    ax.tick_params(labelsize=6)
    ax.set_title("camera track (plasma: time), look-at points, targets (yellow)", fontsize=7)
