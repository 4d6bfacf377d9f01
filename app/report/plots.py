"""Figures in the style of the paper's Fig. 4-6 (matplotlib, written as PNG files)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from gaze.experiments import CompareResult, OscillationResult, StepResult  # noqa: E402

JOINT_STYLE = {
    "eye": dict(color="tab:red", lw=1.6),
    "neck": dict(color="tab:green", lw=1.6),
    "spine": dict(color="tab:blue", lw=1.6),
    "legs": dict(color="tab:brown", lw=1.6),
}
STRATEGY_LABEL = {
    "all": "all joints",
    "no_spine": "spine disabled",
    "eyes_only": "spine and neck disabled",
    "naive": "simple strategy",
}


def save_figure(fig: plt.Figure, path: Path) -> Path:
    """Write ``fig`` as a PNG and free it."""
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_step(result: StepResult, path: Path, shown_steps: int = 260) -> Path:
    """Fig. 4: joint angles, gaze and target around the target's jump."""
    traj = result.trajectory
    n = min(shown_steps, len(traj.target_rad))
    steps = np.arange(n)
    fig, ax = plt.subplots(figsize=(8, 4.5))
    ax.step(steps, traj.target_rad[:n], where="post", color="k", ls="--", lw=1, label="target")
    ax.plot(steps, traj.positions_rad[:n].sum(axis=1), color="0.4", lw=1, label="gaze (sum)")
    for k, name in enumerate(traj.names):
        ax.plot(steps, traj.positions_rad[:n, k], label=name, **JOINT_STYLE.get(name, {}))
        peak = result.peak_step[name]
        if peak < n:
            color = JOINT_STYLE.get(name, {}).get("color", "k")
            ax.plot(peak, traj.positions_rad[peak, k], "o", ms=4, color=color)
    ax.axvline(result.switch_step, color="0.7", lw=0.8)
    ax.set_xlabel(f"time step ({traj.period_s * 1e3:g} ms)")
    ax.set_ylabel("angle [rad]")
    ax.set_title("Response to an instantaneous change of the target (cf. Fig. 4)")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    return save_figure(fig, path)


def plot_oscillation(result: OscillationResult, path: Path) -> Path:
    """Fig. 5: the oscillating target, the joints, and each joint's share of the gaze."""
    traj = result.trajectory
    t = np.arange(len(traj.target_rad)) * traj.period_s
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    ax1.plot(t, traj.target_rad, color="k", lw=0.8, ls="--", label="target")
    for k, name in enumerate(traj.names):
        ax1.plot(t, traj.positions_rad[:, k], label=name, **JOINT_STYLE.get(name, {}))
    ax1.set_ylabel("angle [rad]")
    ax1.grid(alpha=0.3)
    ax1.legend(loc="upper left", fontsize=8, ncol=4)
    starts = np.array([w.start_s for w in result.windows])
    width = starts[1] - starts[0] if len(starts) > 1 else t[-1]
    bottom = np.zeros(len(starts))
    for name in traj.names:
        share = np.array([w.share[name] for w in result.windows])
        ax2.bar(starts, share, width=width, bottom=bottom, align="edge", label=name,
                color=JOINT_STYLE.get(name, {}).get("color"), alpha=0.8, edgecolor="w")
        bottom += share
    ax2.set_ylabel("share of the gaze")
    ax2.set_xlabel("time [s]")
    ax2.set_ylim(0, 1)
    if result.kind == "frequency":
        title = "Target oscillating with rising frequency (cf. Fig. 5a)"
        labels = [f"{w.frequency_hz:.2f} Hz" for w in result.windows]
    else:
        title = "Target oscillating with rising amplitude (cf. Fig. 5b)"
        labels = [f"{w.amplitude_rad:.2f} rad" for w in result.windows]
    ax1.set_title(title)
    top = ax2.secondary_xaxis("top")
    top.set_xticks(starts[::2] + width / 2, labels[::2], fontsize=7)
    return save_figure(fig, path)


def plot_compare(result: CompareResult, path: Path) -> Path:
    """Fig. 6: integrated discomfort, performed work, integrated tracking error per strategy."""
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2))
    names = list(result.metrics)
    x = np.arange(len(result.angles_rad))
    width = 0.8 / len(names)
    fields = [
        ("discomfort_s", "(a) integrated discomfort [s]"),
        ("work_j", "(b) performed work [J]"),
        ("tracking_error_rad_s", "(c) integrated tracking error [rad s]"),
    ]
    for ax, (field, title) in zip(axes, fields):
        for i, name in enumerate(names):
            values = [getattr(m, field) for m in result.metrics[name]]
            ax.bar(x + (i - (len(names) - 1) / 2) * width, values, width,
                   label=STRATEGY_LABEL.get(name, name))
        ax.set_xticks(x, [f"{a:g}" for a in result.angles_rad])
        ax.set_xlabel("object angle [rad]")
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3, axis="y")
        if field == "work_j":
            ax.set_yscale("log")
    axes[0].legend(fontsize=8)
    return save_figure(fig, path)


# --- the human comparison (gaze.human) ---------------------------------------------------------

PROFILE_STYLE = ({"color": "tab:red", "marker": "o"}, {"color": "tab:blue", "marker": "s"},
                 {"color": "tab:green", "marker": "^"})


def _centre_series(ms, attr):
    c = sorted((m for m in ms if m.spec.label == "centre"), key=lambda m: m.spec.amplitude_deg)
    return (np.array([m.spec.amplitude_deg for m in c]),
            np.array([np.nan if getattr(m, attr) is None else getattr(m, attr) for m in c]))


def plot_human_main_sequence(profiles: dict, path: Path) -> Path:
    """Eye peak velocity, eye duration and head peak velocity against the gaze shift, robot
    profiles (shifts from the centre) beside the published ranges (gaze.human_refs.RELATIONS)."""
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.3))
    ax1, ax2, ax3 = axes
    ax1.axhspan(250, 300, xmin=40 / 125, color="0.8", label="monkey head-free plateau ~250-300 "
                "(McCluskey & Cullen 2007), shifts >= 40 deg")
    ax1.plot([40], [500], "kv", ms=7,
             label="human voluntary saccades of 40 deg: moments > 500 deg/s")
    ax1.plot([25], [700], "k_", ms=14, mew=2, label="human: up to 700 deg/s (25 deg saccades)")
    ax2.axhspan(20, 200, color="0.85", label="human saccades ~20-200 ms")
    ax3.axhspan(250, 300, xmin=40 / 125, color="0.8", label="monkey plateau ~250-300 deg/s")
    for (name, ms), st in zip(profiles.items(), PROFILE_STYLE):
        for ax, attr in ((ax1, "eye_peak_velocity_deg_s"), (ax2, "eye_duration_ms"),
                         (ax3, "head_peak_velocity_deg_s")):
            x, y = _centre_series(ms, attr)
            ax.plot(x, y, label=f"robot: {name}", ms=4, **st)
    ax1.set_title("(a) eye peak velocity", fontsize=10)
    ax1.set_ylabel("deg/s")
    ax2.set_title("(b) eye movement duration (onset to end, 10 deg/s)", fontsize=10)
    ax2.set_ylabel("ms")
    ax3.set_title("(c) head (in space) peak velocity", fontsize=10)
    ax3.set_ylabel("deg/s")
    for ax in axes:
        ax.set_xlim(0, 125)
        ax.set_xlabel("gaze shift (target step) [deg], eyes centred")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left" if ax is not ax1 else "upper right")
    ax1.set_ylim(0, 1100)
    return save_figure(fig, path)


def plot_human_head_contribution(profiles: dict, path: Path) -> Path:
    """Head contribution and eye amplitude against the gaze shift, with the human relations."""
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.6))
    amp = np.linspace(0, 120, 2)
    ax1.fill_between(amp, 0.59 * amp, 0.79 * amp, color="0.85",
                     label="human head orientation ~69% of target after 2 s (+-0.1 ours)")
    ax1.axvspan(0, 5, color="0.6", alpha=0.3)
    ax1.axvspan(5, 30, color="0.9", alpha=0.6,
                label="head starts moving: human 5-30 deg (monkey: no head < 20 deg)")
    ax1.axvline(40, color="k", ls=":", lw=1, label="monkey trunk moves from >= 40 deg")
    ax2.axhspan(30, 45, color="0.85", label="eye amplitude saturates ~30-35 (monkey), "
                "~45 deg (human, head braked)")
    for (name, ms), st in zip(profiles.items(), PROFILE_STYLE):
        x, head = _centre_series(ms, "head_amplitude_deg")
        _, final = _centre_series(ms, "head_final_deg")
        _, spine = _centre_series(ms, "spine_amplitude_deg")
        ax1.plot(x, head, label=f"{name}: head at end of its movement", ms=4, **st)
        ax1.plot(x, final, ls="--", color=st["color"], lw=1, label=f"{name}: head after 2 s")
        ax1.plot(x, spine, ls=":", color=st["color"], lw=1.5, label=f"{name}: spine (trunk)")
        _, eye = _centre_series(ms, "eye_amplitude_deg")
        ax2.plot(x, eye, label=f"{name}: eye, eyes centred", ms=4, **st)
        contra = sorted((m for m in ms if m.spec.label == "eyes contralateral"),
                        key=lambda m: m.spec.amplitude_deg)
        ax1.plot([m.spec.amplitude_deg for m in contra],
                 [m.head_amplitude_deg for m in contra], ls="none", marker="x",
                 color=st["color"], label=f"{name}: head, eyes start 14 deg contralateral")
    ax1.set_title("(a) head contribution", fontsize=10)
    ax2.set_title("(b) eye-in-head amplitude", fontsize=10)
    for ax in (ax1, ax2):
        ax.set_xlabel("gaze shift (target step) [deg]")
        ax.set_ylabel("amplitude [deg]")
        ax.set_xlim(0, 125)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")
    return save_figure(fig, path)


def plot_human_onsets(profiles: dict, path: Path, example_deg: float = 60.0) -> Path:
    """Onset lags of neck and spine behind the eye per shift, and one shift's time course."""
    n = len(profiles)
    fig, axes = plt.subplots(1, 1 + n, figsize=(5 + 4.5 * n, 4.3))
    ax = axes[0]
    for i, ((name, ms), st) in enumerate(zip(profiles.items(), PROFILE_STYLE)):
        for j, joint in enumerate(("neck", "spine")):
            pts = [(m.spec.amplitude_deg, m.lag_ms(joint)) for m in ms]
            pts = [(a, v) for a, v in pts if v is not None]
            if pts:
                xs, ys = zip(*pts)
                ax.plot(np.array(xs) + (i - 0.5) * 1.5, ys, ls="none",
                        marker=st["marker"] if j == 0 else "x", color=st["color"],
                        label=f"{name}: {joint} onset - eye onset")
    ax.axhline(0, color="k", lw=0.8)
    ax.set_ylim(-60, 120)
    ax.set_title("(a) onset lags (10 deg/s); human lag in ms: not found", fontsize=9)
    ax.text(0.02, 0.97, "human (natural tapping): head first 48%,\nsimultaneous 37%, eye first "
            "15%\nmonkey (lab): eye, then head, then body", transform=ax.transAxes,
            fontsize=7, va="top")
    ax.set_xlabel("gaze shift [deg]")
    ax.set_ylabel("lag [ms]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    for panel, axp, (name, ms) in zip("bcd", axes[1:], profiles.items()):
        m = next(m for m in ms if m.spec.label == "centre" and m.spec.amplitude_deg == example_deg)
        pos = m.positions_deg
        t = np.arange(len(pos)) * m.period_s * 1e3
        shown = t <= 1500
        for k, joint in enumerate(("eye", "neck", "spine")):
            axp.plot(t[shown], pos[shown, k], label=joint, **JOINT_STYLE[joint])
        axp.plot(t[shown], pos[shown].sum(axis=1), color="0.3", label="gaze")
        axp.plot(t[shown], pos[shown, 1:].sum(axis=1), color="0.5", ls="--", label="head in space")
        axp.axhline(example_deg, color="k", ls=":", lw=0.8)
        axp.set_title(f"({panel}) {name}: {example_deg:g} deg shift from the centre", fontsize=9)
        axp.set_xlabel("time after the target step [ms]")
        axp.set_ylabel("angle [deg]")
        axp.grid(alpha=0.3)
        axp.legend(fontsize=7, loc="center right")
    return save_figure(fig, path)


def plot_human_world_eye(eyes: dict, path: Path, limit_deg: float = 28.65) -> Path:
    """Histogram of the eyes' yaw in the head during the bundled world's simulation."""
    fig, ax = plt.subplots(figsize=(7, 4.2))
    bins = np.linspace(-limit_deg - 2, limit_deg + 2, 47)
    for (name, e), st in zip(eyes.items(), PROFILE_STYLE):
        ax.hist(e, bins=bins, density=True, histtype="step", lw=1.6, color=st["color"],
                label=f"{name}: median |eye| {np.median(np.abs(e)):.1f} deg")
    for x in (-limit_deg, limit_deg):
        ax.axvline(x, color="k", ls=":", lw=1)
    ax.set_title("Eye-in-head yaw during the bundled world (human range: not found)",
                 fontsize=10)
    ax.set_xlabel("eye yaw in the head [deg] (dotted: the eyes' 0.5 rad limit)")
    ax.set_ylabel("density")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return save_figure(fig, path)
