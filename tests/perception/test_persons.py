"""Persons: head-and-shoulders fit, two people, equal distance, half out of frame."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from services.perception.person_pieces import group_pieces, hidden_band_pairs
from services.perception.persons import find_persons

K = {"width": 640, "height": 480, "fx": 525.0, "fy": 525.0, "cx": 319.5, "cy": 239.5}


def _draw_person(depth, cand, x_m, z_m, *, top_m=-0.6):
    """Head (0.17 m wide, 0.24 tall) over shoulders (0.45 m) and a trunk, at lateral x_m, z_m."""
    f = K["fx"]

    def px(x, y):
        return int(round(f * x / z_m + K["cx"])), int(round(f * y / z_m + K["cy"]))

    m = np.zeros(depth.shape, np.uint8)
    hx, hy = px(x_m, top_m + 0.12)
    cv2.ellipse(m, (hx, hy), (int(f * 0.085 / z_m), int(f * 0.12 / z_m)), 0, 0, 360, 1, -1)
    nx0, ny0 = px(x_m - 0.05, top_m + 0.22)
    nx1, ny1 = px(x_m + 0.05, top_m + 0.28)
    cv2.rectangle(m, (nx0, ny0), (nx1, ny1), 1, -1)
    sx0, sy0 = px(x_m - 0.23, top_m + 0.27)
    sx1, sy1 = px(x_m + 0.23, top_m + 1.2)
    cv2.rectangle(m, (sx0, sy0), (sx1, sy1), 1, -1)
    mb = m.astype(bool)
    depth[mb] = int(z_m * 1000)
    cand |= mb
    return mb


def _scene():
    return np.full((480, 640), 3500, np.uint16), np.zeros((480, 640), bool)


def test_two_people_closest_is_user():
    d, c = _scene()
    near = _draw_person(d, c, -0.5, 1.8)
    _draw_person(d, c, 0.6, 2.6)
    r = find_persons(d, c, K)
    assert len(r.persons) == 2 and not r.tie
    u = r.persons[r.user_index]
    assert u.is_user and abs(u.distance_m - np.linalg.norm(u.centroid)) < 1e-9
    assert abs(u.median_depth_m - 1.8) < 0.01
    inter = (r.user_mask & near).sum() / (r.user_mask | near).sum()
    assert inter > 0.97


def test_blob_without_head_is_not_a_person():
    d, c = _scene()
    d[100:400, 200:400] = 2000
    c[100:400, 200:400] = True
    r = find_persons(d, c, K)
    assert r.persons == [] and r.user_index is None


def test_equal_distance_tie_is_deterministic_and_flagged():
    for order in (0, 1):
        d, c = _scene()
        xs = (-0.7, 0.4) if order == 0 else (0.4, -0.7)
        for x in xs:
            _draw_person(d, c, x, 2.0)
        r = find_persons(d, c, K)
        assert r.tie
        assert r.persons[r.user_index].centroid[0] > 0  # nearer the optical axis wins


def test_depth_jump_separates_touching_people():
    d, c = _scene()
    _draw_person(d, c, -0.15, 1.8)
    _draw_person(d, c, 0.15, 2.4)
    r = find_persons(d, c, K)
    assert len(r.persons) == 2


def test_half_out_of_frame_person_found_and_flagged():
    d, c = _scene()
    _draw_person(d, c, -1.08, 2.0)  # about half of the body beyond the left border
    r = find_persons(d, c, K)
    assert r.user_index is not None
    assert r.persons[r.user_index].touches_border


def test_arms_across_the_neck_do_not_split_the_person():
    d, c = _scene()
    body = _draw_person(d, c, 0.0, 2.0)
    # Forearms raised across the neck and upper chest, 20 cm in front: the depth-jump cut
    # separates head, arms and trunk; they are one person again when grouped.
    f = K["fx"]
    y0 = int(f * (-0.6 + 0.20) / 2.0 + K["cy"])
    y1 = int(f * (-0.6 + 0.36) / 2.0 + K["cy"])
    x0 = int(f * -0.35 / 2.0 + K["cx"])
    x1 = int(f * 0.35 / 2.0 + K["cx"])
    d[y0:y1, x0:x1] = 1800
    c[y0:y1, x0:x1] = True
    r = find_persons(d, c, K)
    assert r.user_index is not None
    u = r.user_mask
    assert (u & body).sum() / body.sum() > 0.9


@pytest.mark.parametrize(
    "near_m, nearer, lower_m, joined",
    [
        (1.6, "arms", 2.02, True),  # arms 40 cm in front, across a body bent forward
        (1.2, "arms", 2.02, False),  # 80 cm in front: something else than the body's own arms
        (1.6, "passer-by", 2.02, False),  # larger than the two together: not their arms
        (1.6, "arms", 2.5, False),  # the two behind at different depths: two things
    ],
)
def test_pieces_join_behind_their_own_nearer_arms(near_m, nearer, lower_m, joined):
    # Head and shoulders above, the trunk and legs below, and arms reaching
    # toward the camera across them: the two touch only the arms, and their boxes share rows
    # (no band between them), so neither touching nor a hidden band joins them.
    lab = np.zeros((220, 140), np.int32)
    lab[0:100, 70:140] = 1  # head and shoulders, 10 px right of the trunk
    lab[60:220, 0:60] = 3  # trunk and legs
    lab[40:100, 56:74] = 2  # the arms, over the edge of both
    if nearer == "passer-by":
        lab[:, 30:125] = 2  # over most of both
    depth = np.full(lab.shape, 2000, np.uint16)
    depth[lab == 2] = int(near_m * 1000)
    depth[lab == 3] = int(lower_m * 1000)
    comps = []
    for i, z in ((1, 2.0), (2, near_m), (3, lower_m)):
        ys, xs = np.nonzero(lab == i)
        box = (int(xs.min()), int(ys.min()), int(np.ptp(xs)) + 1, int(np.ptp(ys)) + 1)
        sub = lab[box[1] : box[1] + box[3], box[0] : box[0] + box[2]] == i
        comps.append((i, int(sub.sum()), box, sub, z))
    groups = group_pieces(comps, lab, depth, 0.35, K["fy"], 0.6)
    ids = sorted(sorted(g[0]) for g in groups)
    assert ids == ([[1, 3], [2]] if joined else [[1], [2], [3]])


def _hand_on_head(depth, cand, x_m, z_m, *, top_m=-0.6):
    """Both arms raised straight up at the shoulders' width, hands 40 cm over the head: the
    head-and-shoulders fit finds no head over a shoulder band."""
    f = K["fx"]

    def px(x, y):
        return int(round(f * x / z_m + K["cx"])), int(round(f * y / z_m + K["cy"]))

    for side in (-1, 1):
        xa, ya = px(x_m + side * 0.19, top_m - 0.4)
        xb, yb = px(x_m + side * 0.27, top_m + 0.35)
        xa, xb = min(xa, xb), max(xa, xb)
        depth[ya:yb, xa:xb] = int(z_m * 1000)
        cand[ya:yb, xa:xb] = True
    xa, ya = px(x_m - 0.27, top_m - 0.02)
    xb, yb = px(x_m + 0.27, top_m + 0.06)
    depth[ya:yb, xa:xb] = int(z_m * 1000)  # and the forearms joined over the head
    cand[ya:yb, xa:xb] = True


@pytest.mark.parametrize("scale", [1, 2])
def test_user_whose_fit_fails_is_carried_by_the_prior(scale):
    d, c = _scene()
    _draw_person(d, c, 0.0, 2.0, top_m=-0.3)
    before = find_persons(d, c, K, scale=scale)
    assert before.user_index is not None and not before.persons[0].tracked
    prior = before.persons[0]
    _hand_on_head(d, c, 0.0, 2.0, top_m=-0.3)
    alone = find_persons(d, c, K, scale=scale)
    assert alone.user_index is None  # the fit fails on this frame by itself
    r = find_persons(d, c, K, scale=scale, prior=prior)
    assert r.user_index is not None
    u = r.persons[0]
    assert u.tracked and u.head is not None
    assert abs(u.head.head_cx - prior.head.head_cx) <= scale
    assert abs(u.median_depth_m - 2.0) < 0.02
    # Not carried onto a blob elsewhere, nor onto one at another depth.
    d2, c2 = _scene()
    d2[100:400, 20:150] = 2000
    c2[100:400, 20:150] = True
    assert find_persons(d2, c2, K, scale=scale, prior=prior).user_index is None
    d3, c3 = _scene()
    _draw_person(d3, c3, 0.0, 2.6, top_m=-0.3)
    _hand_on_head(d3, c3, 0.0, 2.6, top_m=-0.3)
    assert find_persons(d3, c3, K, scale=scale, prior=prior).user_index is None


def test_user_track_expires_after_a_gap_or_a_long_carried_run():
    from dataclasses import replace

    from services.perception.user_track import UserTrack

    d, c = _scene()
    _draw_person(d, c, 0.0, 2.0)
    user = find_persons(d, c, K).persons[0]
    tr = UserTrack(max_gap_s=0.5, max_track_s=2.0)
    assert tr.prior(0.0) is None
    tr.update(user, 0.0)
    assert tr.prior(0.1) is user
    assert tr.prior(0.7) is None  # a gap of more than 0.5 s between frames
    carried = replace(user, tracked=True)
    for i in range(1, 20):
        tr.update(carried, 0.1 * i)  # carried over, frame after frame
    assert tr.prior(2.0) is carried  # 2.0 s since the last real fit at 0.0
    tr.update(carried, 2.0)
    assert tr.prior(2.1) is None  # 2.1 s: too long without a real fit
    tr.update(user, 2.2)
    assert tr.prior(2.3) is user  # a real fit starts the clock again


@pytest.mark.parametrize("scale", [1, 2])
def test_the_prior_user_stays_the_user_beside_a_nearer_person(scale):
    d, c = _scene()
    _draw_person(d, c, 0.5, 2.8)
    prior = find_persons(d, c, K, scale=scale).persons[0]
    _draw_person(d, c, -0.6, 2.4)  # someone nearer, walking past
    nearest = find_persons(d, c, K, scale=scale, prior=prior)
    assert abs(nearest.persons[0].median_depth_m - 2.4) < 0.02  # the paper's rule by default
    kept = find_persons(d, c, K, scale=scale, prior=prior, keep_prior=True)
    assert len(kept.persons) == 2 and kept.user_index == 0
    u = kept.persons[0]
    assert u.is_user and abs(u.median_depth_m - 2.8) < 0.02 and not kept.tie
    assert abs(u.centroid[0] - 0.5) < 0.05
    assert kept.user_mask[:, : K["width"] // 2].sum() == 0  # the mask is the kept user's
    # Where the prior user is no more, the nearest is the user.
    d2, c2 = _scene()
    _draw_person(d2, c2, -0.6, 2.4)
    alone = find_persons(d2, c2, K, scale=scale, prior=prior, keep_prior=True)
    assert abs(alone.persons[0].median_depth_m - 2.4) < 0.02


def test_someone_nearer_takes_the_user_over_only_after_switch_s():
    from services.perception.user_track import UserTrack

    d, c = _scene()
    _draw_person(d, c, 0.5, 2.8)
    both_d, both_c = d.copy(), c.copy()
    _draw_person(both_d, both_c, -0.6, 2.2)
    tr = UserTrack(switch_s=3.0)
    users = []
    for i in range(60):  # 10 Hz: the participant alone for 1 s, then someone nearer stays
        t = 0.1 * i
        frame = (d, c) if t < 1.0 else (both_d, both_c)
        found = tr.find(*frame, K, t, scale=2)
        user = found.persons[found.user_index]
        tr.update(user, t, found.persons)
        users.append(round(user.median_depth_m, 1))
    assert users[:10] == [2.8] * 10
    assert set(users[10:40]) == {2.8}  # kept for 3 s with someone nearer
    assert set(users[41:]) == {2.2}  # then the nearer person is the user, and stays so
    assert tr.keeps_user(6.0)  # nobody nearer than the new user: nothing to switch to


def test_run_widths_is_run_at_of_every_row():
    from services.perception.head_shoulders import run_at, run_widths

    rng = np.random.default_rng(7)
    for density in (0.3, 0.7, 0.95, 1.0):
        block = rng.random((12, 17)) < density
        for col in (-1, 0, 5, 16, 17):
            want = [end - start for start, end in (run_at(row, col) for row in block)]
            assert run_widths(block, col).tolist() == want, (density, col)


def _behind_table(band_depth_mm):
    """A person 2.9 m away with legs, a band across the hips (0.25-0.32 m below the optical
    axis) at band_depth_mm: not a candidate, as a static table top is not."""
    d, c = _scene()
    body = _draw_person(d, c, 0.2, 2.9)
    f, z = K["fx"], 2.9
    x0, x1 = int(f * 0.02 / z + K["cx"]), int(f * 0.38 / z + K["cx"])
    y0, y1 = int(f * 0.6 / z + K["cy"]), int(f * 1.3 / z + K["cy"])
    d[y0:y1, x0:x1] = 2900
    c[y0:y1, x0:x1] = True
    body[y0:y1, x0:x1] = True
    b0, b1 = int(f * 0.25 / z + K["cy"]), int(f * 0.32 / z + K["cy"])
    d[b0:b1, :] = band_depth_mm
    c[b0:b1, :] = False
    body[b0:b1, :] = False
    return d, c, body


def test_a_table_top_across_the_user_leaves_one_person():
    # End to end, the united user's box and mask. Here the legs alone fail the
    # head-and-shoulders fit, so the old fragment attachment joined them too; where they pass
    # it (a varied world's trousers did) only the union below keeps them from being a person.
    d, c, body = _behind_table(2300)
    r = find_persons(d, c, K)
    assert len(r.persons) == 1
    u = r.persons[r.user_index]
    ys = np.nonzero(body.any(axis=1))[0]
    assert u.bbox[1] <= ys.min() + 1 and u.bbox[3] >= ys.max()  # head to feet
    inter = (r.user_mask & body).sum() / (r.user_mask | body).sum()
    assert inter > 0.97


@pytest.mark.parametrize(
    "band_mm, rows, joined",
    [
        (2300, 20, True),  # a table top
        (0, 20, False),  # no reading: nothing says it hides anything
        (3500, 20, False),  # the wall seen through the gap
        (2300, 80, False),  # 44 cm of something nearer: another object, not an edge
    ],
)
def test_stacked_pieces_join_across_a_nearer_band_only(band_mm, rows, joined):
    depth = np.full((300, 100), 2900, np.uint16)
    depth[100 : 100 + rows] = band_mm
    top = (1, 6000, (20, 0, 60, 100), np.ones((100, 60), bool), 2.9)
    bottom = (2, 5000, (25, 100 + rows, 50, 100), np.ones((100, 50), bool), 2.92)
    pairs = hidden_band_pairs([top, bottom], depth, K["fy"], merge_m=0.35)
    assert pairs == ([(0, 1)] if joined else [])
    lab = np.zeros((300, 100), np.int32)
    lab[0:100, 20:80] = 1
    lab[100 + rows : 200 + rows, 25:75] = 2
    groups = group_pieces([top, bottom], lab, depth, 0.35, K["fy"], 0.6)
    assert sorted(len(g[0]) for g in groups) == ([2] if joined else [1, 1])
    if joined:
        assert groups[0][2] == (20, 0, 60, 200 + rows) and groups[0][1] == 6000 + 5000
