"""``uavloc track`` / ``uavloc track-degrade`` end to end (in-process, seconds)."""

import json

import numpy as np
import pytest

from uavloc.cli import main
from uavloc.ptz.arena import Arena, ArenaConfig, ArenaDetector
from uavloc.stereo.rig import save_rig
from uavloc.tracking.motfile import MotRows, read_mot, write_mot


def test_degrade_then_track_one_clip_with_metrics(shared_data, tmp_path, capsys):
    labels = shared_data / "halmstad" / "labels" / "IR_DRONE_001_LABELS.csv"
    assert (
        main(
            [
                "track-degrade",
                "--labels",
                str(labels),
                "--image-size",
                "320x256",
                "--out",
                str(tmp_path / "d.txt"),
            ]
        )
        == 0
    )
    det = read_mot(tmp_path / "d.txt")
    assert det.frame.min() >= 1  # MOT frames are 1-based
    rc = main(["track", "--tracker", "bytetrack", "--detections", str(tmp_path / "d.txt"), "--gt", str(labels),
               "--out", str(tmp_path / "t.txt")])  # fmt: skip
    assert rc == 0
    text = capsys.readouterr().out
    assert "NOT " in text and "LTMR" in text and "mota" in text
    tracks = read_mot(tmp_path / "t.txt")
    assert len(tracks) > 0.6 * len(det) and np.all(tracks.ids > 0)


def test_stereo_from_recorded_detections_and_rig(tmp_path, capsys):
    arena = Arena(ArenaConfig(duration_s=4.0, seed=1))
    for j in range(2):
        d = ArenaDetector(arena, j)
        f, b, s = [], [], []
        for k in range(len(arena.times)):
            boxes, scores, _ = d.detect(k)
            f += [k + 1] * len(boxes)
            b.append(boxes)
            s.append(scores)
        write_mot(tmp_path / f"cam{j}.txt", MotRows(np.array(f), -np.ones(len(f), int), np.concatenate(b),
                                                    np.concatenate(s), np.zeros(len(f), int)))  # fmt: skip
    save_rig(tmp_path / "rig.json", arena.cameras,
             {"ptz": {"position": arena.mount.position.tolist(), "R_bw": np.asarray(arena.mount.R_bw).tolist()}})  # fmt: skip
    rc = main(["track", "--detections", str(tmp_path / "cam0.txt"), "--detections", str(tmp_path / "cam1.txt"),
               "--rig", str(tmp_path / "rig.json"), "--out-dir", str(tmp_path / "out")])  # fmt: skip
    assert rc == 0
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["frames_with_point"] > 0.6 * summary["frames"]
    pts = np.loadtxt(tmp_path / "out" / "points.csv", delimiter=",", skiprows=1, ndmin=2)
    truth = arena.positions[pts[:, 0].astype(int)]
    assert np.median(np.linalg.norm(pts[:, 2:5] - truth, axis=1)) < 0.05
    assert (tmp_path / "out" / "ptz_commands.csv").read_text().count("\n") > 10
    lines = (tmp_path / "out" / "latency.jsonl").read_text().splitlines()
    assert "track_ms" in json.loads(lines[5])


def test_arena_run_and_one_line_errors(tmp_path, capsys):
    assert main(["track", "--arena", "random", "--duration-s", "5", "--out-dir", str(tmp_path / "a")]) == 0
    s = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert s["ptz_success_rate"] > 50 and s["median_norm_mm"] < 50
    assert main(["track", "--detections", str(tmp_path / "missing.txt")]) == 2
    assert "no such MOT file" in capsys.readouterr().err
    assert main(["track", "--set", "bogus_key=1", "--detections", str(tmp_path / "a" / "points.csv")]) == 2
    assert "bogus_key" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["track", "--arena", "square"])
