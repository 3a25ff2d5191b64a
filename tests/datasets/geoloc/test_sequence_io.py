"""Sequence writer/reader: round trip, resumable writing, per-frame intrinsics, bare PiLoT folders, bad input."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from datasets.geoloc.writer import SequenceWriter
from uavloc.errors import DataError
from uavloc.geometry import LocalFrame, PinholeCamera, T_cw_from_attitude, gimbal_R_bc, invert, split_pose
from uavloc.sequence.reader import Sequence, find_sequences

FRAME = LocalFrame.from_deg(46.75, 7.63, 610.0)
CAM = PinholeCamera(32, 24, 30.0, 30.0, 15.5, 11.5)


def _frames(n=5, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        pos = np.array([10.0 * i, -5.0 * i, 300.0 + i])
        T = T_cw_from_attitude(pos, 0.3 * i, 0.0, 0.01, R_bc=gimbal_R_bc(pitch=-np.radians(40 + 5 * i)))
        rgb = rng.integers(0, 256, (24, 32, 3), dtype=np.uint8)
        depth = rng.uniform(100, 900, (24, 32)).astype(np.float32)
        depth[0, :4] = 0.0
        out.append((f"{i:05d}.png", rgb, T, depth))
    return out


def _write(folder, frames, **kw):
    w = SequenceWriter(
        folder, [f[0] for f in frames], FRAME, CAM, targets=True, region="r1", condition="fog", **kw
    )
    for name, rgb, T, depth in frames:
        w.write_frame(
            name, rgb, T, t=int(name[:5]) / 30, depth=depth, targets=[f"{name} 1 3.5 4.5 7.6 46.7 612.0 1"]
        )
    return w.finalize()


def test_round_trip(tmp_path):
    frames = _frames()
    seq = Sequence.open(_write(tmp_path / "s", frames))
    assert len(seq) == 5 and seq.region == "r1" and seq.condition == "fog"
    for i, (_, rgb, T, depth) in enumerate(frames):
        assert np.array_equal(seq.image(i), rgb)
        c_true, c_read = split_pose(invert(T))[1], split_pose(invert(seq.T_cw[i]))[1]
        assert np.linalg.norm(c_true - c_read) < 5e-5  # 1e-10 deg and 0.1 mm in the file
        assert np.allclose(seq.T_cw[i][:3, :3], T[:3, :3], atol=1e-7)
        d = seq.depth(i)
        valid = depth > 0
        assert np.all(np.abs(d[valid] - depth[valid]) <= 0.025 + 1e-4) and np.all(d[~valid] == 0)
    t = seq.targets("00002.png")
    assert len(t) == 1 and t[0].visible and t[0].u == 3.5
    assert find_sequences(tmp_path) == [tmp_path / "s"]


def test_npy_depth_and_per_frame_intrinsics(tmp_path):
    frames = _frames(3)
    w = SequenceWriter(tmp_path / "s", [f[0] for f in frames], FRAME, None, depth_format="npy")
    for k, (name, rgb, T, depth) in enumerate(frames):
        w.write_frame(name, rgb, T, depth=depth, camera=PinholeCamera(32, 24, 30.0 + k, 30.0 + k, 15.5, 11.5))
    seq = Sequence.open(w.finalize())
    assert [c.fx for c in seq.cameras] == [30.0, 31.0, 32.0]
    assert np.array_equal(seq.depth(1), frames[1][3])


def test_resume_writes_only_the_missing_frames(tmp_path):
    frames = _frames()
    names = [f[0] for f in frames]
    w = SequenceWriter(tmp_path / "s", names, FRAME, CAM)
    for name, rgb, T, depth in frames[:2]:
        w.write_frame(name, rgb, T, depth=depth)
    (tmp_path / "s" / "images" / names[1]).unlink()  # as if killed before the image of frame 1 landed
    w2 = SequenceWriter(tmp_path / "s", names, FRAME, CAM)
    assert w2.pending() == names[1:]
    for name, rgb, T, depth in frames[1:]:
        w2.write_frame(name, rgb, T, depth=depth)
    w2.finalize()
    ref = _write(tmp_path / "ref", frames)
    for f in ("poses.txt", "manifest.json"):
        a = (tmp_path / "s" / f).read_text()
        b = (ref / f).read_text()
        if f == "manifest.json":
            a, b = json.loads(a), json.loads(b)
            a.pop("region", None), b.pop("region", None), a.pop("condition", None), b.pop("condition", None)
            b["targets"] = a["targets"]
        assert a == b
    with pytest.raises(DataError, match="different sequence"):
        SequenceWriter(tmp_path / "s", names[:3], FRAME, CAM)


def test_bare_pilot_folder(tmp_path):
    seq_dir = _write(tmp_path / "s", _frames(2))
    (seq_dir / "manifest.json").unlink()
    with pytest.raises(DataError, match="camera= and origin="):
        Sequence.open(seq_dir)
    seq = Sequence.open(seq_dir, camera=CAM, origin=FRAME)
    assert len(seq) == 2


@pytest.mark.parametrize(
    "break_it, message",
    [
        (lambda d: (d / "images" / "00003.png").unlink(), "00003.png: missing image"),
        (lambda d: (d / "depth" / "00001.png").unlink(), "missing depth"),
        (lambda d: _edit(d / "poses.txt", 2, lambda p: p[:3] + ["nan"] + p[4:]), r"poses.txt:3: alt is nan"),
        (lambda d: _edit(d / "poses.txt", 0, lambda p: p[:6]), r"poses.txt:1: 6 fields"),
        (
            lambda d: _edit(d / "poses.txt", 1, lambda p: p[:5] + ["abc"] + p[6:]),
            r"poses.txt:2: pitch is 'abc'",
        ),
        (lambda d: _manifest(d, lambda m: m["camera"].update(fx=float("nan"))), "camera: fx must be"),
        (lambda d: _manifest(d, lambda m: m["camera"].update(width=-3)), "camera: width must be"),
        (lambda d: _manifest(d, lambda m: m.update(complete=False)), "incomplete"),
        (lambda d: _manifest(d, lambda m: m.update(format="other")), "format is 'other'"),
        (lambda d: _manifest(d, lambda m: m.update(frames=9)), "frames=9"),
        (lambda d: (d / "poses.txt").unlink(), "poses.txt: missing"),
    ],
)
def test_bad_sequences_give_one_line_errors(tmp_path, break_it, message):
    d = _write(tmp_path / "s", _frames())
    break_it(d)
    with pytest.raises(DataError, match=message) as exc:
        Sequence.open(d)
    assert "\n" not in str(exc.value)


def _edit(path, line, fn):
    lines = path.read_text().splitlines()
    lines[line] = " ".join(fn(lines[line].split()))
    path.write_text("\n".join(lines) + "\n")


def _manifest(d, fn):
    m = json.loads((d / "manifest.json").read_text())
    fn(m)
    (d / "manifest.json").write_text(json.dumps(m, allow_nan=True))


def test_writer_refuses_bad_frames(tmp_path):
    w = SequenceWriter(tmp_path / "s", ["a.png"], FRAME, CAM)
    name, rgb, T, depth = _frames(1)[0]
    with pytest.raises(DataError, match="not a frame"):
        w.write_frame("b.png", rgb, T, depth=depth)
    with pytest.raises(DataError, match="pass depth="):
        w.write_frame("a.png", rgb, T)
    with pytest.raises(DataError, match="uint8 RGB"):
        w.write_frame("a.png", rgb.astype(np.float32), T, depth=depth)
    with pytest.raises(DataError, match="not written yet"):
        w.finalize()
    shutil.rmtree(tmp_path / "s")


def test_find_sequences_follows_symlinked_folders_once(tmp_path):
    real = _write(tmp_path / "data" / "s", _frames(2))
    picked = tmp_path / "picked"
    picked.mkdir()
    (picked / "s_link").symlink_to(real, target_is_directory=True)
    (picked / "loop").symlink_to(picked, target_is_directory=True)  # a cycle must not hang the walk
    assert find_sequences(picked) == [picked / "s_link"]
