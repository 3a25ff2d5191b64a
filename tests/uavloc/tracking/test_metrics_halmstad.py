"""Single-target metrics by hand-counted cases, MOT metrics against known values, and a real Halmstad clip."""

import numpy as np
import pytest

from uavloc.errors import DataError
from uavloc.tracking import (
    make_tracker,
    read_mot,
    single_target_metrics,
    track_sequence,
    trajectories,
    write_mot,
)
from uavloc.tracking.halmstad import degrade, read_halmstad_labels, single_target_clips
from uavloc.tracking.mot_metrics import mot_metrics
from uavloc.tracking.single_target import pool_single_target


def test_trajectories_and_paper_metrics_by_hand():
    # id 7 on frames 0-9, gap at 10, id 7 again 11-14, id 9 on 20-59; detections on frames 0-59 minus 10, 15-19
    frames = np.r_[np.arange(0, 10), np.arange(11, 15), np.arange(20, 60)]
    ids = np.r_[np.full(10, 7), np.full(4, 7), np.full(40, 9)]
    det = np.setdiff1d(np.arange(60), np.r_[10, np.arange(15, 20)])
    assert trajectories(frames, ids) == [(7, 0, 10), (7, 11, 4), (9, 20, 40)]
    r = single_target_metrics(frames, ids, det, long_track_frames=30)
    assert (r.NOT, r.TL) == (2, 40)
    assert r.ATL == pytest.approx(54 / 3)
    assert r.MR == pytest.approx(100 * 54 / 54)
    assert r.LTMR == pytest.approx(100 * 40 / 54)
    pooled = pool_single_target([r, r])
    assert pooled["NOT"] == 4 and pooled["TL"] == 40 and pooled["MR"] == pytest.approx(100.0)


def test_mot_metrics_known_values():
    gt = np.array([[f, 1, 0, 0, 10, 10] for f in range(1, 11)], float)
    pred = gt.copy()
    pred[5:, 1] = 2  # an identity switch halfway
    pred = pred[pred[:, 0] != 3]  # one miss
    m = mot_metrics(gt, pred)
    assert m["num_switches"] == 1
    assert m["mota"] == pytest.approx(1 - (1 + 1) / 10)
    assert m["idf1"] == pytest.approx(2 * 5 / (10 + 9))  # best id covers frames 6-10 (5 of them)
    perfect = mot_metrics(gt, gt)
    assert perfect["mota"] == pytest.approx(1.0) and perfect["idf1"] == pytest.approx(1.0)


def test_hota_by_trackeval_known_values():
    pytest.importorskip("trackeval", reason="HOTA needs `pip install --no-deps trackeval` (see mot_metrics)")
    gt = np.array([[f, 1, 0, 0, 10, 10] for f in range(1, 11)], float)
    pred = gt.copy()
    pred[5:, 1] = 2
    m = mot_metrics(gt, pred, hota=True)
    # every detection matches at IoU 1: DetA = 1; AssA = 5/10 for both halves -> HOTA = sqrt(0.5)
    assert m["DetA"] == pytest.approx(1.0) and m["AssA"] == pytest.approx(0.5)
    assert m["HOTA"] == pytest.approx(np.sqrt(0.5))
    assert mot_metrics(gt, gt, hota=True)["HOTA"] == pytest.approx(1.0)


def test_halmstad_clip_tracks_with_degraded_detections(shared_data, tmp_path):
    root = shared_data / "halmstad"
    gt = read_halmstad_labels(root / "labels" / "V_DRONE_001_LABELS.csv")
    assert len(gt) == 301 and set(gt.ids.tolist()) == {1}
    det = degrade(gt, (640, 512), seed=0)
    det2 = degrade(gt, (640, 512), seed=0)
    np.testing.assert_array_equal(det.boxes, det2.boxes)  # seeded
    assert 0.6 * len(gt) < len(det) < 1.3 * len(gt)
    write_mot(tmp_path / "det.txt", det)
    det_back = read_mot(tmp_path / "det.txt")
    np.testing.assert_allclose(det_back.boxes, det.boxes, atol=0.01)
    for kind in ("bytetrack", "botsort"):
        tr = track_sequence(make_tracker(kind), det_back, frames=range(int(gt.frame.max()) + 1))
        r = single_target_metrics(tr.frame, tr.ids, det_back.frame)
        assert r.NOT >= 1 and r.MR > 80.0 and r.TL >= 20
        m = mot_metrics(gt.as_mot6(), tr.as_mot6())
        assert m["mota"] > 0.6 and m["idf1"] > 0.7


def test_single_target_clip_listing_and_bad_files(shared_data, tmp_path):
    clips = single_target_clips(shared_data / "halmstad")
    assert "V_DRONE_001" in clips and "IR_BIRD_007" not in clips  # IR_BIRD_007 has two birds per frame
    with pytest.raises(DataError, match="no such Halmstad"):
        read_halmstad_labels(tmp_path / "x_LABELS.csv")
    bad = tmp_path / "y_LABELS.csv"
    bad.write_text("frame,label,x,y,width,height\n0,DRONE,1,2,three,4\n")
    with pytest.raises(DataError, match="malformed"):
        read_halmstad_labels(bad)
