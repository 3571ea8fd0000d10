"""The nisa service on a real router: a level per declared pose, on change, latched."""

from __future__ import annotations

import time

import numpy as np
from nisa_person import Scene, ellipsoid_person

from schemas import AccessibilityLevel, Ellipsoid, StaticPose, topics
from services.nisa.components import pose_components
from services.nisa.scale import nisa_level
from services.nisa.service import NisaService, NisaSettings
from services.runtime import Service, ServiceThread, wait_until


def static_pose(
    pose_id: int,
    *,
    lower_yaw: float,
    upper_yaw: float,
    forearms: float = 0.0,
    end_frame: int | None = None,
) -> tuple[StaticPose, tuple[str, int]]:
    scene = Scene(pitch_deg=5.0)
    parts = ellipsoid_person(
        scene, lower_yaw=lower_yaw, upper_yaw=upper_yaw, forearms_forward=forearms
    )
    comp = pose_components(parts, gravity=scene.gravity)
    expected = nisa_level(comp.lower_trunk, comp.upper_trunk, comp.lean, comp.arms)
    ellipsoids = [
        Ellipsoid(
            part=name,
            center=tuple(map(float, p.center)),
            axes=tuple(map(float, p.axes)),
            rotation=tuple(map(float, np.asarray(p.rotation).reshape(-1))),
        )
        for name, p in parts.items()
    ]
    msg = StaticPose(
        pose_id=pose_id,
        start_frame=10 * pose_id,
        declared_frame=10 * pose_id + 120,
        end_frame=end_frame,
        start_time_s=pose_id,
        declared_time_s=pose_id + 4.0,
        capture_time_s=time.time(),
        ellipsoids=ellipsoids,
        gravity=tuple(map(float, scene.gravity)),
    )
    return msg, expected


def _client(settings):
    c = Service(settings)
    c.name = "client"
    c.open()
    return c


def test_levels_on_declare_and_change_and_for_late_joiners(router, settings_for):
    got: list[AccessibilityLevel] = []
    svc = NisaService(settings_for(router, NisaSettings))
    with ServiceThread(svc):
        c = _client(settings_for(router))
        try:
            c.bus.subscribe(topics.LEVEL, got.append)
            pub = c.bus.publisher(topics.STATIC_POSE)
            assert c.bus.wait_for_subscribers(pub)
            toward, exp_toward = static_pose(1, lower_yaw=0.0, upper_yaw=0.0)
            away, exp_away = static_pose(2, lower_yaw=40.0, upper_yaw=35.0)
            assert exp_toward[0] == "IV" and exp_away[0] == "I"
            pub.put(toward)
            assert wait_until(lambda: len(got) == 1)
            pub.put(toward)  # the same pose again, unchanged: no new level
            pub.put(away)
            assert wait_until(lambda: len(got) == 2)
            time.sleep(0.3)
            assert [(m.pose_id, m.level, m.finer) for m in got] == [
                (1, *exp_toward),
                (2, *exp_away),
            ]
            assert got[0].components.lower_trunk == "T" and got[0].method == "multimodal"
            assert got[0].start_frame == toward.start_frame
            # late joiner: the latest level is there without waiting for a new pose
            late: list[AccessibilityLevel] = []
            c2 = _client(settings_for(router))
            try:
                c2.bus.subscribe(topics.LEVEL, late.append)
                assert wait_until(lambda: len(late) == 1, 5)
                assert late[0].pose_id == 2
            finally:
                c2.close()
        finally:
            c.close()
    assert svc.health.snapshot().stages["nisa"].count == 3
