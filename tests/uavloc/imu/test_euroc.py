"""EuRoC readers on the real V1_02 sample, writer round trip, and one-line errors on bad files."""

from __future__ import annotations

import numpy as np
import pytest

from uavloc.errors import DataError
from uavloc.imu import read_euroc_groundtruth, read_euroc_imu, read_imu_sensor_yaml
from uavloc.imu.euroc import write_euroc_groundtruth, write_euroc_imu


@pytest.fixture(scope="module")
def mav0(shared_data):
    return shared_data / "euroc_v102" / "mav0"


def test_real_imu_and_groundtruth(mav0):
    imu = read_euroc_imu(mav0 / "imu0" / "data.csv")
    assert len(imu) == 7999 and imu.rate_hz == pytest.approx(200.0, abs=0.01)
    assert imu.t_ns.dtype == np.int64 and imu.t_ns[0] == 1403715523912140000  # ns kept exactly
    # first data row of the file, read independently
    first = (mav0 / "imu0" / "data.csv").read_text().splitlines()[1].split(",")
    np.testing.assert_allclose(imu.gyro[0], [float(x) for x in first[1:4]])
    np.testing.assert_allclose(imu.accel[0], [float(x) for x in first[4:7]])
    assert 9.0 < np.linalg.norm(imu.accel, axis=1).mean() < 10.6  # specific force ~ g
    gt = read_euroc_groundtruth(mav0)
    row = [float(x) for x in (mav0 / "gt0" / "data.csv").read_text().splitlines()[1].split(",")]
    q_file = np.array(row[4:8])  # w-first in the file
    np.testing.assert_allclose(gt.q[0], q_file * np.sign(q_file[0]) / np.linalg.norm(q_file), atol=1e-12)
    assert np.all(gt.q[:, 0] >= 0) and np.allclose(np.linalg.norm(gt.q, axis=1), 1)
    np.testing.assert_allclose(gt.p[0], row[1:4])
    np.testing.assert_allclose(gt.bg[0], row[11:14])
    np.testing.assert_allclose(gt.ba[0], row[14:17])
    info = read_imu_sensor_yaml(mav0 / "imu0")
    assert info.rate_hz == 200 and info.gyro_noise_density == pytest.approx(1.6968e-4)
    assert info.accel_random_walk == pytest.approx(3.0e-3) and np.allclose(info.T_BS, np.eye(4))


def test_round_trip(tmp_path, mav0):
    imu = read_euroc_imu(mav0 / "imu0")
    gt = read_euroc_groundtruth(mav0 / "gt0" / "data.csv")
    write_euroc_imu(tmp_path / "imu0" / "data.csv", imu)
    write_euroc_groundtruth(tmp_path / "gt.csv", gt)
    imu2, gt2 = read_euroc_imu(tmp_path / "imu0"), read_euroc_groundtruth(tmp_path / "gt.csv")
    assert np.array_equal(imu2.t_ns, imu.t_ns) and np.allclose(imu2.gyro, imu.gyro, rtol=1e-9)
    assert np.allclose(gt2.q, gt.q, atol=1e-9) and np.allclose(gt2.v, gt.v)


def test_bad_files(tmp_path):
    with pytest.raises(DataError, match="no such IMU file"):
        read_euroc_imu(tmp_path / "missing.csv")
    bad = tmp_path / "bad.csv"
    bad.write_text("#header\n1,2,3\n")
    with pytest.raises(DataError, match="columns"):
        read_euroc_imu(bad)
    bad.write_text("#header\n1,a,0,0,0,0,9.8\n")
    with pytest.raises(DataError, match="non-numeric"):
        read_euroc_imu(bad)
    bad.write_text("#h\n2,0,0,0,0,0,9.8\n1,0,0,0,0,0,9.8\n")
    with pytest.raises(DataError, match="increase"):
        read_euroc_imu(bad)


def test_bad_sensor_yaml(tmp_path, mav0):
    """A corrupt number in the real sensor.yaml is a one-line DataError naming the file."""
    text = (mav0 / "imu0" / "sensor.yaml").read_text()
    bad = tmp_path / "sensor.yaml"
    bad.write_text(text.replace("0.0, 0.0, 0.0, 1.0", "0.0, 0.0, zero, 1.0", 1))
    assert bad.read_text() != text
    with pytest.raises(DataError, match="T_BS has a non-numeric value"):
        read_imu_sensor_yaml(bad)
    bad.write_text(text.replace("rate_hz: 200", "rate_hz: 2.0.0", 1))
    assert bad.read_text() != text
    with pytest.raises(DataError, match="'rate_hz: 2.0.0' is not a number"):
        read_imu_sensor_yaml(bad)
