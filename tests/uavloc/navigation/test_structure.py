"""The structure layer: normals against the planes they were sampled from, the point-to-plane fit
against the offset applied, its covariance against the surfaces seen, and the navigator's use of it."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from uavloc.errors import ConfigError
from uavloc.navigation.config import InitConfig, NavigationConfig, load_navigation_config
from uavloc.navigation.maps import FrameSegments, SegmentMap, local_map
from uavloc.navigation.matching import SegmentMatcher
from uavloc.navigation.structure import StructureLayer, point_normals

STRUCTURE, BOX = 1, 0


def _plane(rng, origin, u, v, n=2000, size=3.0, noise=0.005):
    a, b = rng.uniform(0, size, (2, n))
    return origin + a[:, None] * u + b[:, None] * v + rng.normal(0, noise, (n, 3))


def _corner(rng, walls=("floor", "x", "y")):
    """Floor z=0, walls x=0 and y=0 (each 3 m square), as requested."""
    planes = {
        "floor": _plane(rng, np.zeros(3), np.array([1.0, 0, 0]), np.array([0, 1.0, 0])),
        "x": _plane(rng, np.zeros(3), np.array([0, 1.0, 0]), np.array([0, 0, 1.0])),
        "y": _plane(rng, np.zeros(3), np.array([1.0, 0, 0]), np.array([0, 0, 1.0])),
    }
    return np.concatenate([planes[w] for w in walls])


def _map(points_by_label):
    segs = [(lab, p) for lab, p in points_by_label]
    pts = np.concatenate([p for _, p in segs])
    offsets = np.r_[0, np.cumsum([len(p) for _, p in segs])]
    n = len(segs)
    return SegmentMap(ids=np.arange(n), descriptors=np.eye(n, 4), centroids=np.stack([p.mean(0) for _, p in segs]),
                      labels=[lab for lab, _ in segs], centres_px=np.zeros((n, 2)), points=pts, offsets=offsets)  # fmt: skip


def test_normals_match_the_planes_and_edges_are_not_flat():
    rng = np.random.default_rng(0)
    floor = _plane(rng, np.zeros(3), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]))
    normals, flat = point_normals(floor, k=20)
    assert flat.mean() > 0.95
    assert np.percentile(np.abs(normals[:, 2]), 5) > 0.99  # +-z, the floor's normal
    blob = rng.normal(0, 0.3, (2000, 3))
    assert point_normals(blob, k=20)[1].mean() < 0.05


@pytest.mark.parametrize("offset", [[0.15, -0.1, 0.08], [-0.3, 0.2, -0.25]])
def test_a_corner_pins_all_three_axes(offset):
    rng = np.random.default_rng(1)
    layer = StructureLayer(
        _map([(STRUCTURE, _corner(rng)), (BOX, rng.normal(2, 0.1, (300, 3)))]), (STRUCTURE,)
    )
    assert len(layer) and np.all(layer.points.max(0) < 3.1)  # the box is not structure
    seen = _corner(np.random.default_rng(2))[::10] + offset  # another sampling, placed wrongly
    fit = layer.align(seen, iterations=6, max_nn_m=0.25)
    np.testing.assert_allclose(fit.offset, -np.asarray(offset), atol=0.01)
    assert fit.overlap > 0.95
    w = np.linalg.eigvalsh(fit.information)
    assert w.sum() == pytest.approx(1.0, abs=0.03) and w.min() > 0.3  # three planes, each pins its axis: 1/3
    cov = fit.covariance(0.2, 0.01)
    assert np.allclose(np.sqrt(np.diag(cov)), 0.2, rtol=0.15)


def test_one_wall_pins_only_its_normal():
    rng = np.random.default_rng(3)
    layer = StructureLayer(_map([(STRUCTURE, _corner(rng, ("x",)))]), (STRUCTURE,))
    seen = _corner(np.random.default_rng(4), ("x",))[::10] + [0.12, 0.3, -0.2]
    fit = layer.align(seen, iterations=4, max_nn_m=0.25)
    assert abs(fit.offset[0] + 0.12) < 0.01  # moved back along the normal
    assert np.abs(fit.offset[1:]).max() < 0.05  # and not along the wall (nothing there to fit)
    sigma = np.sqrt(np.diag(fit.covariance(0.2, 0.01)))
    assert sigma[0] < 0.25 and sigma[1] > 1.0 and sigma[2] > 1.0  # the wall says nothing about y, z


def test_points_beyond_the_mapped_surface_do_not_pull():
    """A ceiling the map never saw: its points' nearest map points are wall-top edges; left out."""
    rng = np.random.default_rng(5)
    layer = StructureLayer(_map([(STRUCTURE, _corner(rng))]), (STRUCTURE,))
    ceiling = _plane(rng, np.array([0, 0, 3.1]), np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), n=600)
    seen = np.concatenate([_corner(np.random.default_rng(6))[::10], ceiling])
    fit = layer.align(seen, iterations=4, max_nn_m=0.25)
    np.testing.assert_allclose(fit.offset, 0.0, atol=0.01)


def test_frame_subset_and_matcher_rows():
    rng = np.random.default_rng(7)
    segs = [rng.normal(i, 0.05, (20 + i, 3)) for i in range(4)]
    frame = FrameSegments.from_list(0.0, segs, [0, 1, 0, 1], np.arange(8.0).reshape(4, 2),
                                    descriptors=np.eye(4), instance_ids=[5, 6, 7, 8])  # fmt: skip
    sub = frame.subset(np.array([False, True, False, True]))
    assert len(sub) == 2 and list(sub.instance_ids) == [6, 8] and list(sub.labels) == [1, 1]
    np.testing.assert_array_equal(sub.segment(1), segs[3])
    np.testing.assert_array_equal(sub.descriptors, np.eye(4)[[1, 3]])
    assert len(frame.subset(np.zeros(4, bool))) == 0
    gmap = _map([(0, segs[0] + 0.01), (1, segs[1] + 0.01), (0, segs[2] + 0.01), (1, segs[3] + 0.01)])
    gmap.descriptors = np.eye(4, dtype=np.float32)
    m = SegmentMatcher(gmap, rows=gmap.labels != 1).match(local_map(frame, np.eye(4)))
    assert set(m.map.tolist()) == {0, 2} and list(m.local) == [0, 2]  # label 1 never matched


def test_structure_config_is_checked():
    assert NavigationConfig().structure_labels == ()
    assert load_navigation_config(None, {"structure_labels": [1, 3]}).structure_labels == (1, 3)
    with pytest.raises(ConfigError, match="structure_labels"):
        NavigationConfig(structure_labels=["walls"])
    with pytest.raises(ConfigError, match="structure_sigma_m"):
        NavigationConfig(structure_sigma_m=0.0)


def test_the_navigator_fits_structure_and_describes_only_the_objects():
    from uavloc.geometry import PinholeCamera
    from uavloc.navigation.pipeline import Navigator

    rng = np.random.default_rng(8)
    box = rng.normal([2.0, 2.0, 0.3], 0.1, (400, 3))
    gmap = _map([(STRUCTURE, _corner(rng)), (BOX, box)])
    gmap.descriptors = np.array([[0, 1, 0, 0], [1, 0, 0, 0]], np.float32)
    described = []

    def describe(segments):
        described.append([len(s) for s in segments])
        return np.tile(np.float32([1, 0, 0, 0]), (len(segments), 1))

    camera = PinholeCamera(640, 480, 500.0, 500.0, 320.0, 240.0)
    centre = np.array([1.5, 1.5, -1.0])  # camera = body, axes aligned with the world: every point ahead
    seen_w = [_corner(np.random.default_rng(9))[::5], box[::2] + rng.normal(0, 0.005, (200, 3))]
    frame = FrameSegments.from_list(0.0, [p - centre for p in seen_w], [STRUCTURE, BOX], np.zeros((2, 2)))
    errors = {}
    for names, kind in ((["Box", "Building"], "landmarks+structure"), (None, "landmarks")):
        gmap.meta = {"class_names": names} if names else {}  # the default structure_classes: Building
        # raw centroids for the box: its points are the map's own, so its centroid is exact
        cfg = NavigationConfig(use_pnp=False, init=InitConfig(sigma_p_m=0.5), centroid_refinement="none")
        nav = Navigator(gmap, camera, np.eye(4), cfg, describe)
        start = centre + [0.12, -0.1, 0.08]
        nav.initialize(0.0, start, np.zeros(3), np.array([1.0, 0, 0, 0]))
        nav.add_imu(0.0, np.zeros(3), np.array([0.0, 0.0, 9.81]))
        described.clear()
        row = nav.add_frame(copy.deepcopy(frame))
        assert row["kind"] == kind and row["accepted"]
        errors[kind] = np.linalg.norm(nav.ekf.state.p - centre)
        if names:
            assert described == [[200]]  # the box only: the structure is fitted, not described
            assert row["structure_overlap"] > 0.9
    assert errors["landmarks+structure"] < 0.2 * np.linalg.norm(start - centre)


def test_structure_classes_are_found_in_the_maps_class_names():
    cfg = NavigationConfig()
    assert cfg.structure_ids(["Box", "building", "Chair"]) == (1,)  # case-insensitive
    assert cfg.structure_ids(None) == ()
    assert NavigationConfig(structure_labels=[4]).structure_ids(["Box", "Building"]) == (4,)  # ids win
    assert NavigationConfig(structure_classes=[]).structure_ids(["Box", "Building"]) == ()
    with pytest.raises(ConfigError, match="structure_classes"):
        NavigationConfig(structure_classes="Building")


def test_the_live_front_end_leaves_structure_undescribed():
    from uavloc.geometry import PinholeCamera
    from uavloc.navigation.frontend import SegmentFrontEnd
    from uavloc.navigation.realtime import CapturedFrame

    camera = PinholeCamera(160, 120, 100.0, 100.0, 80.0, 60.0)
    front = SegmentFrontEnd(None, camera, {"min_points": 10}, class_names=["Box", "Building"])
    masks = np.zeros((2, 120, 160), bool)
    masks[0, 10:50, 10:50], masks[1, 60:110, 60:150] = True, True
    out = (masks, np.array([0, 1]), np.array([0.9, 0.9]))
    frame = CapturedFrame(0.0, np.zeros((120, 160, 3), np.uint8), np.full((120, 160), 2.0))
    calls = []

    def describe(segments):
        calls.append(len(segments))
        return np.ones((len(segments), 4), np.float32)

    segs = front.stages(describe, skip_labels=[1])[1]((frame, out))
    assert list(segs.labels) == [0, 1] and calls == [1]
    np.testing.assert_array_equal(segs.descriptors, [[1, 1, 1, 1], [0, 0, 0, 0]])
    only = front.stages(describe, skip_labels=[0, 1])[1]((frame, out))
    assert only.descriptors.shape == (2, 0) and calls == [1]


@pytest.mark.parametrize("offset", [[0.1, 0.0, 0.0], [0.0, 0.0, 0.1], [0.08, -0.06, 0.05]])
def test_real_kinect_depth_the_fit_undoes_a_shift(shared_data, offset):
    """The real TUM frame (Kinect depth, its own noise): the map from even pixels, the frame from odd
    ones moved by a known offset; the fit must move them back and say which directions it pinned."""
    from datasets.segmap.rgbd import TUM_K, read_depth_png

    depth = read_depth_png(shared_data / "rgbd_frames" / "TUM_depth.png")
    K = np.asarray(TUM_K)
    v, u = np.mgrid[0 : depth.shape[0], 0 : depth.shape[1]]
    ok = (depth > 0) & (depth < 5.0)

    def back_project(mask):
        z = depth[mask]
        return np.c_[(u[mask] - K[0, 2]) * z / K[0, 0], (v[mask] - K[1, 2]) * z / K[1, 1], z]

    layer = StructureLayer(_map([(STRUCTURE, back_project(ok & (v % 2 == 0) & (u % 2 == 0)))]), (STRUCTURE,))
    seen = back_project(ok & (v % 2 == 1) & (u % 2 == 1))
    seen = seen[:: len(seen) // 300]
    weights = 1.0 / ((0.002 * seen[:, 2] ** 2) ** 2 + 0.05**2)
    fit = layer.align(seen + offset, iterations=4, max_nn_m=0.25, weights=weights, probe_iterations=2)
    assert fit.overlap > 0.9
    np.testing.assert_allclose(fit.offset, -np.asarray(offset), atol=0.01)
    info = np.linalg.eigvalsh(3.0 * fit.information)
    assert info[1] > 0.5  # at least two directions pinned by the scene's planes


def test_between_segmenter_runs_the_structure_masks_are_reused_on_new_depth():
    """segment_every=2: the segmenter sees frames 0 and 2; frames 1 and 3 get frame 0's / 2's wall
    mask, eroded, on their own depth, and no object."""
    from uavloc.geometry import PinholeCamera
    from uavloc.navigation.frontend import SegmentFrontEnd
    from uavloc.navigation.realtime import CapturedFrame

    camera = PinholeCamera(160, 120, 100.0, 100.0, 80.0, 60.0)
    masks = np.zeros((2, 120, 160), bool)
    masks[0, 10:50, 10:50], masks[1, 60:110, 60:150] = True, True
    seen = []

    def segmenter(rgb):
        seen.append(int(rgb[0, 0, 0]))
        return masks, np.array([0, 1]), np.array([0.9, 0.8])

    front = SegmentFrontEnd(segmenter, camera, {"min_points": 10, "pixel_stride": 1, "voxel_m": 0.0},
                            class_names=["Box", "Building"])  # fmt: skip
    segment, extract = front.stages(None, skip_labels=[1], segment_every=2, reused_mask_erode_px=4)
    out = []
    for k in range(4):
        frame = CapturedFrame(k / 30, np.full((120, 160, 3), k, np.uint8), np.full((120, 160), 2.0 + k))
        out.append(extract(segment(frame)))
    assert seen == [0, 2] and front.mask_counts == {"segmented": 2, "reused": 2}
    for k in (0, 2):
        assert list(out[k].labels) == [0, 1]
    for k in (1, 3):
        assert list(out[k].labels) == [1]
        pts = out[k].points
        np.testing.assert_allclose(pts[:, 2], 2.0 + k)  # this frame's depth
        u = np.round(pts[:, 0] / pts[:, 2] * 100.0 + 80.0).astype(int)
        v = np.round(pts[:, 1] / pts[:, 2] * 100.0 + 60.0).astype(int)
        assert (u.min(), u.max(), v.min(), v.max()) == (64, 145, 64, 105)  # 4 px in from each edge
        assert len(pts) == (145 - 64 + 1) * (105 - 64 + 1)
    # the stand-in for frames the segmenter has no time for: nothing before the first segmented
    # frame, then that frame's walls
    segment, extract = front.stages(None, skip_labels=[1])
    frame = CapturedFrame(0.0, np.zeros((120, 160, 3), np.uint8), np.full((120, 160), 2.0))
    assert len(extract(front.fill_stage(frame))) == 0
    assert list(extract(segment(frame)).labels) == [0, 1]
    assert list(extract(front.fill_stage(frame)).labels) == [1]
    with pytest.raises(ConfigError, match="no structure class"):
        front.stages(None, skip_labels=[], segment_every=2)
    with pytest.raises(ConfigError, match="structure classes"):
        front.stages(None, skip_labels=[])
        front.fill_stage(frame)
    with pytest.raises(ConfigError, match="segment_every"):
        NavigationConfig(segment_every=0)
