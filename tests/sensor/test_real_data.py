import cv2
import numpy as np
import pytest
import scipy.io

from services.sensor.importers import import_xtion, lzf_decompress, main, read_pcd
from services.sensor.registration import register_depth
from services.sensor.session_check import check_session
from services.sensor.session_format import SessionReader


@pytest.fixture
def data(shared_dir):
    def get(*parts):
        p = shared_dir.joinpath("data", *parts)
        if not p.exists():
            pytest.skip(f"{p} not present")
        return p

    return get


def _edge_distance(depth, colour):
    """Mean distance (px) from each depth edge to the nearest colour edge."""
    grey = cv2.cvtColor(colour, cv2.COLOR_BGR2GRAY)
    ce = cv2.Canny(cv2.GaussianBlur(grey, (5, 5), 0), 40, 120)
    dist = cv2.distanceTransform((ce == 0).astype(np.uint8), cv2.DIST_L2, 3)
    d = depth.astype(np.float32)
    valid = cv2.erode((depth > 0).astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    gx = np.abs(cv2.Sobel(d, cv2.CV_32F, 1, 0)) + np.abs(cv2.Sobel(d, cv2.CV_32F, 0, 1))
    de = valid & (gx > 0.4 * d)  # jumps of ~10% of the depth: object boundaries
    return float(dist[de].mean()), int(de.sum())


def test_lzf_literal_and_overlapping_reference():
    # literal "ab", then a back reference of length 5 at distance 2: "ababa"
    data = bytes([1]) + b"ab" + bytes([(3 << 5) | 0, 1])
    assert lzf_decompress(data, 7) == b"abababa"
    with pytest.raises(ValueError):
        lzf_decompress(data, 8)


def test_xtion_registration_aligns_depth_with_colour(data):
    root = data("rgbd-real", "xtion_people")
    cp = scipy.io.loadmat(str(root / "cameraparametersAsus.mat"))["cam_params"][0, 0]
    before, after = [], []
    for k in (30, 40, 60):
        colour = cv2.imread(str(root / "images1" / f"images{k:08d}.jpg"))
        raw = scipy.io.loadmat(str(root / "images1" / f"images{k:08d}.mat"))["depth_array"]
        reg = register_depth(
            raw.astype(np.uint16), cp["Kdepth"], cp["Krgb"], cp["R"], cp["T"], colour.shape[:2]
        )
        before.append(_edge_distance(raw, colour)[0])
        after.append(_edge_distance(reg, colour)[0])
    print(
        f"depth-edge to colour-edge distance: raw {np.mean(before):.2f} px, "
        f"registered {np.mean(after):.2f} px"
    )
    assert np.mean(after) < 0.85 * np.mean(before)


def test_xtion_import(tmp_path, data):
    root = data("rgbd-real", "xtion_people")
    out = import_xtion(root / "images1", tmp_path / "x", fps=10.0, max_frames=6)
    r = SessionReader(out)
    assert (
        len(r) == 6
        and r[5].timestamp_s == pytest.approx(0.5)
        and r.meta.fx == pytest.approx(534.29, abs=0.01)
        and r.gravity is None
    )
    assert len(r.background()) == 1
    rep = check_session(out)
    assert rep.ok, rep.problems


def test_pcd_reader_and_pcl_import(tmp_path, data):
    pcd = data("rgbd-real", "pcl_kinect", "five_people.pcd")
    hdr, f = read_pcd(pcd)
    assert hdr["DATA"] == ["binary_compressed"] and f["x"].shape == (307200,)
    z = f["z"].reshape(480, 640)
    ok = np.isfinite(z)
    assert 0.5 < ok.mean() < 1.0 and 0.4 < np.nanmedian(z) < 6.0
    assert main(["pcl", str(pcd), str(tmp_path / "p")]) == 0
    r = SessionReader(tmp_path / "p")
    assert r.meta.fx == pytest.approx(525.0, rel=0.01) and len(r.background()) == 3
    fr = r[0]
    assert np.array_equal(fr.depth_mm > 0, ok)
    assert fr.color_bgr.reshape(-1, 3).std(axis=0).min() > 10  # a real image, not zeros
    assert main(["pcl", str(tmp_path / "missing.pcd"), str(tmp_path / "q")]) == 2
    assert main(["kinect9", str(pcd), str(tmp_path / "q")]) == 2
