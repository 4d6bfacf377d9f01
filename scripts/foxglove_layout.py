"""Writes docs/foxglove_layout.json, the Foxglove layout of the live view and of logs: both
cameras with their annotations, the room in 3-D, plots of the gaze joints (readings and
commands) and of the voice, and the decision as a raw message. Built with foxglove-sdk's
``foxglove.layouts``; the joints' indices come from the robot config's actuator order.

Run: python scripts/foxglove_layout.py [--config FILE] [--out docs/foxglove_layout.json]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

PLOTTED = ("neck_yaw", "eye_yaw_left", "spine_yaw", "neck_pitch", "eye_pitch_left")


def layout(cfg) -> dict:
    """The layout as a JSON object, for ``cfg``'s cameras and actuators."""
    import foxglove.layouts as fl

    from app.view.encoder import SCENE_TOPIC, VOICE_TOPIC, annotations_topic, image_topic

    names = [a.name for a in cfg.actuators]
    cameras = [fl.SplitItem(content=fl.ImagePanel(
        title=f"{c.name} camera", config=fl.ImageConfig(image_mode=fl.ImageModeConfig(
            image_topic=image_topic(c.name), annotations={
                annotations_topic(c.name): fl.ImageAnnotationSettings(visible=True)}))))
        for c in cfg.cameras]
    room = fl.ThreeDeePanel(title="room from above", config=fl.ThreeDeeConfig(
        fixed_frame="world", follow_tf="world",
        topics={SCENE_TOPIC: fl.BaseRendererSceneUpdateTopicSettings(visible=True)},
        camera_state=fl.ThreeDeeCameraState(distance=9.0, perspective=True, phi=25.0,
                                            target=(2.0, 0.0, 0.0), theta_offset=180.0)))
    joints = []
    for name in PLOTTED:
        if name not in names:
            continue
        i = names.index(name)
        joints += [fl.PlotSeries(value=f"/joints.positions_rad[{i}]", label=f"{name} reading"),
                   fl.PlotSeries(value=f"/joints.commands_rad[{i}]", label=f"{name} command",
                                 line_style="dashed")]
    plots = fl.PlotPanel(title="gaze joints (rad)", config=fl.PlotConfig(
        paths=joints, show_legend=True, following_view_width=20.0))
    voice = fl.PlotPanel(title="voice activity and sound direction", config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=f"{VOICE_TOPIC}.voiced", label="voiced"),
               fl.PlotSeries(value=f"{VOICE_TOPIC}.sound.azimuth_rad",
                             label="sound azimuth (rad)")],
        show_legend=True, following_view_width=20.0))
    decision = fl.RawMessagesPanel(title="decision", config=fl.RawMessagesConfig(
        topic_path="/decision", expansion="all"))
    content = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(proportion=3, content=fl.SplitContainer(direction="row", items=[
            *cameras, fl.SplitItem(content=room)])),
        fl.SplitItem(proportion=2, content=fl.SplitContainer(direction="row", items=[
            fl.SplitItem(proportion=2, content=plots), fl.SplitItem(content=voice),
            fl.SplitItem(content=decision)]))])
    return json.loads(fl.Layout(content=content).to_json())


def main() -> int:
    from config.loader import load_config

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--config", metavar="FILE", help="robot config merged over the bundled one")
    p.add_argument("--out", default=str(ROOT / "docs" / "foxglove_layout.json"))
    args = p.parse_args()
    Path(args.out).write_text(json.dumps(layout(load_config(args.config)), indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
