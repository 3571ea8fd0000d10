"""A Foxglove layout for one robot's channels (foxglove-sdk's layout types, JSON out).

Import it in Foxglove with "Layouts" -> "Import from file". Left: the colour image with the
calibration and the part boxes drawn on it; right: the seven ellipsoids and the skeleton in
3-D (display frame ``camera``); below: what was said (robot, participant, operator), the finer
accessibility scale over time and the interaction state.
"""

from __future__ import annotations

import foxglove.layouts as fl

from .foxglove_channels import FoxgloveConverter


def robot_layout(robot_id: str) -> fl.Layout:
    """The layout of ``robot_id``'s channels (see foxglove_channels.py for what each carries)."""
    c = FoxgloveConverter(robot_id)
    image = fl.ImagePanel(
        title="camera: part boxes",
        config=fl.ImageConfig(
            image_mode=fl.ImageModeConfig(
                image_topic=c.color.topic,
                calibration_topic=c.calibration.topic,
                annotations={c.part_boxes.topic: fl.ImageAnnotationSettings(visible=True)},
            )
        ),
    )
    scene = fl.ThreeDeePanel(
        title="ellipsoid model and skeleton",
        config=fl.ThreeDeeConfig(
            follow_tf="camera",
            topics={
                c.ellipsoids.topic: fl.BaseRendererSceneUpdateTopicSettings(visible=True),
                c.skeleton.topic: fl.BaseRendererSceneUpdateTopicSettings(visible=True),
            },
        ),
    )
    log = fl.LogPanel(title="what was said", config=fl.LogConfig(topic_to_render=c.log.topic))
    level = c.json["nisa/level"].topic
    plot = fl.PlotPanel(
        title="accessibility, finer scale 1-12",
        config=fl.PlotConfig(
            paths=[
                fl.PlotSeries(
                    value=f"{level}.finer", label="finer", enabled=True, line_interpolation="step"
                )
            ],
            min_y_value=1,
            max_y_value=12,
        ),
    )
    state = fl.RawMessagesPanel(
        title="interaction state",
        config=fl.RawMessagesConfig(topic_path=c.json["behaviour/state"].topic),
    )
    top = fl.SplitContainer(
        direction="row",
        items=[
            fl.SplitItem(proportion=1, content=image),
            fl.SplitItem(proportion=1, content=scene),
        ],
    )
    bottom = fl.SplitContainer(
        direction="row",
        items=[
            fl.SplitItem(proportion=2, content=log),
            fl.SplitItem(proportion=1, content=plot),
            fl.SplitItem(proportion=1, content=state),
        ],
    )
    return fl.Layout(
        content=fl.SplitContainer(
            direction="column",
            items=[
                fl.SplitItem(proportion=2, content=top),
                fl.SplitItem(proportion=1, content=bottom),
            ],
        )
    )
