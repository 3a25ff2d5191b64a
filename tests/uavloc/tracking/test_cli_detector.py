"""``uavloc track --model det.onnx --video clip.mp4``: the real uavloc.detect runtime feeds the tracker.

The detector is an untrained tiny YOLO exported through the project's one export path (the wiring is
under test, not detection quality); the video is a real Halmstad IR clip.
"""

import pytest

from uavloc.cli import main


@pytest.fixture(scope="module")
def tiny_yolo_onnx(tmp_path_factory):
    torch = pytest.importorskip("torch")
    from export.onnx_export import export_onnx
    from models.yolo import YoloDetector

    torch.manual_seed(0)
    net = YoloDetector(n_classes=4, class_names=["AIRPLANE", "BIRD", "DRONE", "HELICOPTER"],
                       width_multiple=0.125, image_size=64)  # fmt: skip
    path, _ = export_onnx(net, tmp_path_factory.mktemp("det") / "tiny.onnx", dynamo=False)  # ~10 s on 2 cores
    return path


def _short_clip(src, dst, frames=20):
    import cv2

    cap = cv2.VideoCapture(str(src))
    writer = None
    for _ in range(frames):
        ok, bgr = cap.read()
        assert ok
        if writer is None:
            writer = cv2.VideoWriter(
                str(dst), cv2.VideoWriter_fourcc(*"mp4v"), 30, (bgr.shape[1], bgr.shape[0])
            )
        writer.write(bgr)
    writer.release()
    return dst


def test_track_runs_the_onnx_detector_on_video_frames(tiny_yolo_onnx, shared_data, tmp_path, capsys):
    clip = _short_clip(shared_data / "halmstad" / "videos" / "IR_DRONE_001.mp4", tmp_path / "clip.mp4")
    rc = main(["track", "--model", str(tiny_yolo_onnx), "--video", str(clip), "--tracker", "botsort",
               "--out", str(tmp_path / "t.txt")])  # fmt: skip
    assert rc == 0
    out = capsys.readouterr().out
    assert out.startswith("20 frames")  # every decoded frame went through detect + track
    assert (tmp_path / "t.txt").is_file()


def test_stereo_pipeline_runs_the_onnx_detector_on_two_videos(tiny_yolo_onnx, shared_data, tmp_path, capsys):
    import json

    from uavloc.ptz.arena import Arena
    from uavloc.stereo.rig import save_rig

    a = _short_clip(shared_data / "halmstad" / "videos" / "IR_DRONE_001.mp4", tmp_path / "a.mp4", frames=10)
    b = _short_clip(shared_data / "halmstad" / "videos" / "IR_DRONE_002.mp4", tmp_path / "b.mp4", frames=10)
    arena = Arena()
    save_rig(tmp_path / "rig.json", arena.cameras, {"ptz": {"position": [4, 5.5, 1.5], "yaw_deg": -90}})
    rc = main(["track", "--model", str(tiny_yolo_onnx), "--video", str(a), "--video", str(b), "--rig",
               str(tmp_path / "rig.json"), "--out-dir", str(tmp_path / "out"), "--set", "with_reid=true"])  # fmt: skip
    assert rc == 0
    log = [json.loads(x) for x in (tmp_path / "out" / "latency.jsonl").read_text().splitlines()]
    assert len(log) == 10 and all(len(r["detect_ms"]) == 2 and r["detect_max_ms"] > 0 for r in log)
