"""Draws the live view's panels from a log's view channels with matplotlib, for
docs/live_view.png where no Foxglove can run (no network here): both cameras with the
annotations the view serves, the scene from above, the gaze joints and the decision. Every
mark comes from the log's /camera/*/annotations, /scene, /joints and /decision messages,
decoded as a viewer decodes them (protobuf by the schema in the log).

Run: python scripts/render_view.py LOG.mcap --at 6.0 [--out docs/live_view.png]
"""

from __future__ import annotations

import argparse
import base64
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _rgba(c: dict) -> tuple:
    return (c.get("r", 0.0), c.get("g", 0.0), c.get("b", 0.0), c.get("a", 1.0))


def read(path: str) -> dict[str, list[tuple[float, object]]]:
    """Every message of the log by topic: (stamp s, decoded: image array, dict)."""
    import cv2
    from mcap.reader import make_reader

    from app.view.client import protobuf_decoder

    out: dict[str, list] = {}
    decoders: dict[int, object] = {}
    with open(path, "rb") as f:
        for schema, channel, msg in make_reader(f).iter_messages():
            t = msg.log_time / 1e9
            if channel.message_encoding == "protobuf":
                if channel.id not in decoders:
                    decoders[channel.id] = protobuf_decoder(
                        schema.name, base64.b64encode(schema.data).decode())
                value = decoders[channel.id](msg.data)  # type: ignore[operator]
            else:
                value = json.loads(msg.data)
                if schema.name == "foxglove.CompressedImage":
                    jpeg = np.frombuffer(base64.b64decode(value["data"]), np.uint8)
                    value = cv2.imdecode(jpeg, cv2.IMREAD_COLOR)[:, :, ::-1]
                elif schema.name == "foxglove.RawAudio":
                    continue
            out.setdefault(channel.topic, []).append((t, value))
    return out


def at(series: list, t: float):
    """The last message at or before ``t`` (the first if none)."""
    before = [m for m in series if m[0] <= t + 1e-9]
    return (before[-1] if before else series[0])


def draw_image(ax, image, ann: dict, title: str) -> None:
    ax.imshow(image)
    for p in ann["points"]:
        pts = np.array([[q["x"], q["y"]] for q in p["points"]])
        pts = np.vstack([pts, pts[:1]])
        ax.plot(pts[:, 0], pts[:, 1], color=_rgba(p["outline_color"]),
                lw=p["thickness"] * 0.8)
    for t in ann["texts"]:
        bg = t.get("background_color")
        ax.text(t["position"]["x"], t["position"]["y"], t["text"], va="top", fontsize=7,
                color=_rgba(t["text_color"]),
                bbox=None if not bg or bg.get("a", 0) == 0 else
                dict(facecolor=_rgba(bg), edgecolor="none", pad=1))
    ax.set_title(title, fontsize=9)
    ax.axis("off")


def draw_scene(ax, update: dict) -> None:
    """The scene seen from above (x forward up the page, y to the left)."""
    from matplotlib.patches import Ellipse

    def xy(p: dict) -> tuple[float, float]:
        return -p["position"]["y"], p["position"]["x"]

    for e in update["entities"]:
        for line in e["lines"]:
            pts = np.array([[-q["y"], q["x"]] for q in line["points"]])
            ax.plot(pts[:, 0], pts[:, 1], color=_rgba(line["color"]),
                    lw=0.5 if e["id"] == "floor" else 1.8)
        for c in e["cubes"]:
            u, v = xy(c["pose"])
            sx, sy = c["size"]["x"], c["size"]["y"]
            ax.add_patch(__import__("matplotlib.patches", fromlist=["Rectangle"]).Rectangle(
                (u - sy / 2, v - sx / 2), sy, sx, color=_rgba(c["color"])))
        for s in e["spheres"]:
            u, v = xy(s["pose"])
            q = s["pose"]["orientation"]
            yaw = np.degrees(2 * np.arctan2(q.get("z", 0.0), q.get("w", 1.0)))
            ax.add_patch(Ellipse((u, v), s["size"]["y"], s["size"]["x"], angle=-yaw,
                                 color=_rgba(s["color"])))
        for a in e["arrows"]:
            u, v = xy(a["pose"])
            q = a["pose"]["orientation"]
            x, y, z, w = (q.get(k, 0.0) for k in "xyzw")
            d = np.array([1 - 2 * (y * y + z * z), 2 * (x * y + w * z)])
            d = d / max(1e-9, np.linalg.norm(d)) * a["shaft_length"]
            ax.annotate("", (u - d[1], v + d[0]), (u, v), arrowprops=dict(
                arrowstyle="->", color=_rgba(a["color"]), lw=1.8))
        for t in e["texts"]:
            u, v = xy(t["pose"])
            ax.text(u, v, t["text"], fontsize=7, color=_rgba(t["color"]), ha="center")
    ax.set_aspect("equal")
    ax.set_xlim(-4, 4)
    ax.set_ylim(-0.5, 6)
    ax.set_title("room from above (/scene)", fontsize=9)
    ax.tick_params(labelsize=7)


def main() -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from config.loader import load_config

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("log")
    p.add_argument("--at", type=float, default=6.0, help="the moment to draw, s")
    p.add_argument("--out", default=str(ROOT / "docs" / "live_view.png"))
    args = p.parse_args()
    msgs = read(args.log)
    t_img, wide = at(msgs["/camera/wide/image"], args.at)
    fig = plt.figure(figsize=(15, 8.5))
    grid = fig.add_gridspec(2, 3, height_ratios=[3, 2])
    for k, cam in enumerate(("wide", "narrow")):
        t, image = at(msgs[f"/camera/{cam}/image"], t_img)
        ann = next(a for s, a in msgs[f"/camera/{cam}/annotations"] if abs(s - t) < 1e-6)
        draw_image(fig.add_subplot(grid[0, k]), image, ann,
                   f"/camera/{cam}/image + annotations, t = {t:.2f} s")
    draw_scene(fig.add_subplot(grid[0, 2]), at(msgs["/scene"], t_img)[1])
    names = [a.name for a in load_config().actuators]
    ax = fig.add_subplot(grid[1, :2])
    joints = msgs["/joints"]
    ts = np.array([s for s, _ in joints])
    for name in ("neck_yaw", "eye_yaw_left", "spine_yaw"):
        i = names.index(name)
        line, = ax.plot(ts, [m["positions_rad"][i] for _, m in joints], lw=1,
                        label=f"{name} reading")
        ax.plot(ts, [m.get("commands_rad", [np.nan] * len(names))[i] for _, m in joints],
                lw=1, ls="--", color=line.get_color(), label=f"{name} command")
    ax.axvline(t_img, color="k", lw=0.8)
    ax.set_xlabel("t (s)", fontsize=8)
    ax.set_title("/joints (Plot panel)", fontsize=9)
    ax.legend(fontsize=7, ncol=3)
    ax.tick_params(labelsize=7)
    _, decision = at(msgs["/decision"], t_img)
    tx = fig.add_subplot(grid[1, 2])
    tx.axis("off")
    tx.set_title("/decision (Raw Message panel)", fontsize=9)
    tx.text(0.0, 1.0, json.dumps(decision, indent=1), va="top", family="monospace",
            fontsize=7, transform=tx.transAxes)
    fig.suptitle(f"Robotinho live view, drawn from {Path(args.log).name}'s view channels "
                 "with matplotlib (not a Foxglove screenshot)", fontsize=10)
    fig.tight_layout()
    fig.savefig(args.out, dpi=90)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
