"""The files a simulation (or a replay) leaves: the annotated video of both cameras, the
top view of belief against truth, the joint trajectories, and ``summary.json``."""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Generic, TypeVar, overload

import cv2
import numpy as np

from app.errors import UserError
from attention.metrics import attention_share
from attention.records import Decision
from attention.speaker_metrics import speaker_attention
from perception.measurements import FrameResult

T = TypeVar("T")
SERIES_CAPACITY = 4000  # samples a thinned series keeps at most (a 40 s run has 500)


class ThinnedSeries(Sequence[T], Generic[T]):
    """A series sampled for plots that stays bounded however long the run: it keeps every
    ``every``-th sample appended, and on reaching ``capacity`` drops every other one and doubles
    ``every``; the first sample and the latest are always in it. Below capacity it is all."""

    def __init__(self, capacity: int = SERIES_CAPACITY) -> None:
        if capacity < 2:
            raise ValueError("capacity must be >= 2")
        self.capacity = capacity
        self.every = 1
        self.appended = 0
        self._kept: list[T] = []
        self._latest: list[T] = []  # the latest sample when it is not one of the kept ones

    def append(self, item: T) -> None:
        """Add the next sample (kept if its index is a multiple of ``every``)."""
        if self.appended % self.every == 0:
            self._kept.append(item)
            self._latest = []
            if len(self._kept) >= self.capacity:
                self._kept = self._kept[::2]
                self.every *= 2
                if (self.appended % self.every) != 0:  # the newest was just dropped
                    self._latest = [item]
        else:
            self._latest = [item]
        self.appended += 1

    def _items(self) -> list[T]:
        return self._kept + self._latest if self._latest else self._kept

    def __len__(self) -> int:
        return len(self._kept) + len(self._latest)

    @overload
    def __getitem__(self, i: int) -> T: ...

    @overload
    def __getitem__(self, i: slice) -> list[T]: ...

    def __getitem__(self, i: int | slice) -> T | list[T]:
        return self._items()[i]

    def __iter__(self) -> Iterator[T]:
        return iter(self._items())


class VideoOut:
    """Both cameras side by side, with detections, their track ids and the focus drawn; while
    the robot explains an exhibit, what it points at and what it says (``saying``).
    ``scale``: each camera's panel at this fraction of its resolution (0.5: a quarter of the
    pixels to encode, the encoder's cost about a third)."""

    def __init__(self, path: Path, width: int, height: int, fps: float,
                 panels: int = 2, scale: float = 1.0) -> None:
        self.path = path
        self.scale = scale
        # even sizes (the encoder's 4:2:0 chroma); at scale 1 the cameras' own
        self.panel = ((width, height) if scale == 1.0 else
                      (2 * max(1, round(width * scale / 2)), 2 * max(1, round(height * scale / 2))))
        self.size = (panels * self.panel[0], self.panel[1])
        self.writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps,
                                      self.size)
        if not self.writer.isOpened():
            raise UserError(f"{path}: cannot write a video there")
        self.frames = 0

    def add(self, t_s: float, results: list[FrameResult], decision: Decision | None,
            tracks: dict[int, tuple[float, float, float]], saying: str | None = None) -> None:
        focus = decision.gaze.track_id if decision is not None else None
        same = len({r.frame.image.shape for r in results}) == 1
        pw, ph = self.panel
        if self.scale != 1.0:  # each image scaled straight into its panel
            first = results[0].frame.image
            frame = np.empty((ph, len(results) * pw, *first.shape[2:]), first.dtype)
            panels = [frame[:, i * pw:(i + 1) * pw] for i in range(len(results))]
        elif same:  # each image copied once, straight into its panel of the frame
            first = results[0].frame.image
            pw = first.shape[1]
            frame = np.empty((first.shape[0], len(results) * pw, *first.shape[2:]), first.dtype)
            panels = [frame[:, i * pw:(i + 1) * pw] for i in range(len(results))]
        else:  # cameras of different sizes (a log's): side by side, then scaled to the video
            panels = [np.empty_like(r.frame.image) for r in results]
        font = max(self.scale, 0.7)  # text shrinks less than the pictures, to stay legible
        for res, img in zip(results, panels):
            src = res.frame.image
            if self.scale != 1.0:
                img[:] = cv2.resize(src, (pw, ph), interpolation=cv2.INTER_LINEAR)
            else:
                img[:] = src
            sx, sy = img.shape[1] / src.shape[1], img.shape[0] / src.shape[0]
            for det, m in zip(res.detections, res.measurements):
                tid = _nearest(tracks, m.position_m())
                colour = (0, 0, 255) if tid is not None and tid == focus else (0, 255, 0)
                x, y = round(det.x_px * sx), round(det.y_px * sy)
                w, h = round(det.w_px * sx), round(det.h_px * sy)
                cv2.rectangle(img, (x, y), (x + w, y + h), colour, 2 if font >= 1 else 1)
                label = f"#{tid}" if tid is not None else "?"
                cv2.putText(img, f"{label} {m.range_m:.1f}m", (x, max(round(14 * font), y - 6)),
                            cv2.FONT_HERSHEY_SIMPLEX, 0.5 * font, colour, 1, cv2.LINE_AA)
            cv2.putText(img, f"{res.frame.camera}  t={t_s:6.2f}s", (8, round(20 * font)),
                        cv2.FONT_HERSHEY_SIMPLEX, 0.55 * font, (255, 255, 255), 1, cv2.LINE_AA)
        if self.scale == 1.0 and not same:
            frame = np.hstack(panels)
        if decision is not None:
            g = decision.gaze
            text = f"focus: {g.kind} {g.name} ({g.reason})"
            if decision.pointing is not None:
                text += f"  pointing at {decision.pointing.exhibit}"
                if saying:
                    cv2.putText(frame, f'explaining the {decision.pointing.exhibit}: '
                                f'"{saying}"', (8, frame.shape[0] - round(40 * font)),
                                cv2.FONT_HERSHEY_SIMPLEX, 0.7 * font, (0, 200, 255),
                                2 if font >= 1 else 1, cv2.LINE_AA)
            cv2.putText(frame, text, (8, frame.shape[0] - round(12 * font)),
                        cv2.FONT_HERSHEY_SIMPLEX, 0.6 * font, (0, 255, 255), 1, cv2.LINE_AA)
        if frame.shape[1::-1] != self.size:
            frame = cv2.resize(frame, self.size)
        self.writer.write(frame)
        self.frames += 1

    def close(self) -> None:
        self.writer.release()


def _nearest(tracks: dict[int, tuple[float, float, float]], pos) -> int | None:
    best, dist = None, 0.8
    for tid, p in tracks.items():
        d = math.dist(p, pos)
        if d < dist:
            best, dist = tid, d
    return best


def explanations(pointing: Sequence) -> list[dict]:
    """The explanations of a run from its pointing samples (``app.sim.simulation.
    PointingSample``, one per decision while pointing): per run of one exhibit, its arm, start
    and end, and the upper arm's angle off the exhibit (degrees) at the start, at its least
    and at the end."""
    runs: list[list] = []
    for p in pointing:
        if runs and runs[-1][-1].exhibit == p.exhibit and p.stamp_s - runs[-1][-1].stamp_s < 0.5:
            runs[-1].append(p)
        else:
            runs.append([p])
    out = []
    for run in runs:
        err = [math.degrees(p.aim_error_rad) for p in run]
        best = run[int(np.argmin(err))]
        out.append({"exhibit": run[0].exhibit, "arm": run[0].arm,
                    "start_s": round(run[0].stamp_s, 3), "end_s": round(run[-1].stamp_s, 3),
                    "aim_error_deg": {"start": round(err[0], 2), "min": round(min(err), 2),
                                      "end": round(err[-1], 2)},
                    "best": best})
    return out


def plot_top_view(path: Path, truth_frames, exhibits, room_m: tuple[float, float],
                  pointing: Sequence = ()) -> Path:
    """Belief against truth from above (x forward, y left), the robot at the origin; with the
    run's ``pointing`` samples, each explanation's pointing ray (the arm at its best aim,
    from the shoulder) and the line to its exhibit."""
    from app.report.plots import plt, save_figure

    fig, ax = plt.subplots(figsize=(7, 7))
    names = sorted({n for f in truth_frames for n in f.truth})
    for i, name in enumerate(names):
        pts = np.array([f.truth[name][:2] for f in truth_frames if name in f.truth])
        ax.plot(pts[:, 1], pts[:, 0], "-", lw=3, alpha=0.35, color=f"C{i}",
                label=f"{name} (truth)")
    ids = sorted({i for f in truth_frames for i in f.estimates})
    for tid in ids:
        pts = np.array([f.estimates[tid][:2] for f in truth_frames if tid in f.estimates])
        ax.plot(pts[:, 1], pts[:, 0], ".", ms=2, color="k")
        ax.annotate(f"#{tid}", (pts[-1, 1], pts[-1, 0]), fontsize=8)
    for ex in exhibits:
        ax.plot(ex.position_m[1], ex.position_m[0], "s", color="tab:orange")
        ax.annotate(ex.name, (ex.position_m[1], ex.position_m[0]), fontsize=8)
    for k, run in enumerate(explanations(pointing)):
        best = run["best"]
        sh, d, ex = (np.asarray(v) for v in (best.shoulder_m, best.direction, best.exhibit_m))
        reach = 1.15 * float(np.linalg.norm(ex - sh))
        tip = sh + reach * d
        ax.plot([sh[1], ex[1]], [sh[0], ex[0]], ":", color="tab:orange", lw=1)
        ax.plot([sh[1], tip[1]], [sh[0], tip[0]], "-", color="tab:red", lw=2,
                label="pointing ray" if k == 0 else None)
        ax.plot(ex[1], ex[0], "*", ms=16, color="tab:orange", mec="k",
                label="explained exhibit" if k == 0 else None)
        ax.annotate(f"{run['start_s']:.1f}-{run['end_s']:.1f} s, "
                    f"{run['aim_error_deg']['min']:.1f} deg off",
                    (ex[1], ex[0]), xytext=(-40, -26), textcoords="offset points", fontsize=7,
                    color="tab:red")
    ax.plot(0, 0, "^", ms=12, color="tab:red", label="robot")
    ax.set_xlim(room_m[1] / 2, -room_m[1] / 2)  # y to the left, as seen from above
    ax.set_ylim(-0.5, room_m[0])
    ax.set_xlabel("y [m] (left)")
    ax.set_ylabel("x [m] (forward)")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper right")
    ax.set_title("belief (black dots, track ids) against truth (lines)")
    return save_figure(fig, path)


FACE_PLOTTED = ("upper_eyelids", "jaw_left", "mouth_left_vertical", "mouth_left_horizontal",
                "brow_left_inner")  # one of each pair stands for both


def plot_joints(path: Path, joints: Sequence[tuple[float, dict[str, float]]],
                body: Sequence[tuple[float, dict[str, float]]] = (),
                spans: Sequence[dict] = (), utterances: Sequence[tuple[float, str]] = ()
                ) -> Path:
    """The gaze joints over time, yaw above pitch (one eye stands for both); with ``body``
    (readings of the arms and the face), the arms' and the face's joints below, the
    explanations (``spans``, from ``explanations``) shaded and the ``utterances`` named."""
    from app.report.plots import plt, save_figure

    t = np.array([j[0] for j in joints])
    names = list(joints[0][1]) if joints else []
    rows = 4 if body else 2
    fig, axes = plt.subplots(rows, 1, figsize=(10, 3 * rows), sharex=True)
    ax1, ax2 = axes[0], axes[1]
    for name in names:
        if name.endswith("_right"):
            continue
        ax = ax1 if "yaw" in name else ax2
        ax.plot(t, [j[1][name] for j in joints], label=name.replace("_left", ""))
    ax1.set_ylabel("yaw [rad]")
    ax2.set_ylabel("pitch [rad]")
    ax1.set_title("gaze joints (eyes, neck, spine)")
    if body:
        tb = np.array([b[0] for b in body])
        body_names = list(body[0][1])
        arms = [n for n in body_names if "shoulder_pitch" in n or "shoulder_roll" in n
                or "elbow" in n]
        face = [n for n in FACE_PLOTTED if n in body_names]
        for name in arms:
            axes[2].plot(tb, [b[1][name] for b in body], label=name, lw=1.2)
        for name in face:
            axes[3].plot(tb, [b[1][name] for b in body], label=name, lw=1.0)
        axes[2].set_ylabel("arms [rad]")
        axes[2].set_title("arms (pointing while explaining, shaded)")
        axes[3].set_ylabel("face [rad]")
        axes[3].set_title("face: lids (+ lowers; blinks), jaw and mouth (speech), brows "
                          "(greeting)")
        for t0, text in utterances:
            axes[2].annotate(f'"{text}"', (t0, 1.0), xycoords=("data", "axes fraction"),
                             xytext=(2, -12), textcoords="offset points", fontsize=8)
    for span in spans:
        for ax in axes:
            ax.axvspan(span["start_s"], span["end_s"], color="tab:orange", alpha=0.15)
    axes[-1].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right", ncol=2)
    return save_figure(fig, path)


def speaker_summary(focus_log, turns, end_s: float, view_log=None) -> dict:
    """``attention.speaker_metrics`` of a run as summary figures (``view_log``: who was in a
    camera's view, as ``speaker_attention`` takes it)."""
    sa = speaker_attention(focus_log, turns, end_s, view_log=view_log)
    lat = [x for x in sa.latencies_s if math.isfinite(x)]
    return {"share": round(sa.share, 4) if math.isfinite(sa.share) else None,
            "speech_s": round(sa.speech_s, 2),
            "latency_ms_median": round(1e3 * sa.latency_median_s, 1)
            if sa.latencies_s and math.isfinite(sa.latency_median_s) else None,
            "latencies_ms": [round(1e3 * x, 1) if math.isfinite(x) else None
                             for x in sa.latencies_s],
            "speakers_never_reached": len(sa.latencies_s) - len(lat),
            "turns_away_over_0.3s": sa.turns_away(0.3),
            "longest_away_s": round(max(sa.away_s, default=0.0), 2),
            "turns_away_from_visible_over_0.3s": sa.turns_away_from_visible(0.3),
            "longest_away_from_visible_s": round(max(sa.away_visible_s, default=0.0), 2)}


def gaze_error_summary(errors: Sequence[tuple[float, bool]]) -> dict:
    """Median and 90th percentile of the gaze camera's angle off the attended person's face
    (degrees), over all settled cycles and over those while that person walked."""
    out: dict = {}
    for key, sel in (("all", [e for e, _ in errors]), ("walking", [e for e, w in errors if w])):
        deg = np.degrees(sel) if sel else None
        out[key] = None if deg is None else {
            "median": round(float(np.median(deg)), 3),
            "p90": round(float(np.percentile(deg, 90)), 3), "cycles": len(sel)}
    return out


def summary(duration_s: float, counts, log, loop_summary: dict,
            turns: Sequence[tuple[str, float, float]] = ()) -> dict:
    """The run's figures, rounded so that the same run gives the same bytes; ``turns``: the
    true speech turns, for the speaker-attention figures."""
    metrics = log.tracking.result() if log.tracking.frames else None
    shares = attention_share(log.focus, end_s=duration_s) if log.focus else {}
    latency = {name: round((log.first_eye_command[name] - t0) * 1e3, 1)
               for name, t0 in sorted(log.first_visible.items())
               if name in log.first_eye_command and log.first_eye_command[name] >= t0}

    def r(x: float) -> float:
        return round(float(x), 4)

    return {
        "duration_s": r(duration_s),
        "frames": counts.frames,
        "detections": counts.detections,
        "audio_blocks": counts.audio_blocks,
        "voiced_blocks": counts.voiced_blocks,
        "id_switches": metrics.id_switches if metrics else 0,
        "position_rmse_m": r(metrics.rmse_m) if metrics else None,
        "mota": r(metrics.mota) if metrics else None,
        "attention_share": {("nobody" if k is None else str(k)): r(v)
                            for k, v in sorted(shares.items(), key=lambda kv: str(kv[0]))},
        "latency_ms": latency,
        "speaker": speaker_summary(log.focus, turns, duration_s,
                                   getattr(log, "in_view", None)),
        "gaze_error_deg": gaze_error_summary(log.gaze_error),
        "utterances": [{"t_s": r(t), "text": text} for t, text in log.utterances],
        "explanations": [{k: v for k, v in e.items() if k != "best"}
                         for e in explanations(getattr(log, "pointing", ()))],
        "face": getattr(log, "face", None),
        "smoothness": log.smoothness.result(),
        "loop": {"cycles": loop_summary["cycles"], "missed": loop_summary["missed"],
                 "controller_errors": loop_summary["controller_errors"],
                 "decoder_errors": loop_summary["link"].get("bad_crc", 0)
                 + loop_summary["link"].get("bad_length", 0),
                 "safety": loop_summary["safety"]},
    }
