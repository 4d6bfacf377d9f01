"""What a simulation's run leaves for its outputs (``app.sim.simulation``), bounded however
long it runs."""

from __future__ import annotations

from dataclasses import dataclass, field

from app.report.sim_outputs import ThinnedSeries
from attention.metrics import ClearMot
from attention.metrics import Frame as TruthFrame
from gaze.smoothness import SmoothnessMeter


@dataclass
class SimLog:
    """What a run leaves for its outputs, bounded however long it runs: CLEAR MOT counted as
    it goes, truth, belief and joints thinned for the plots, the focus as run lengths."""

    tracking: ClearMot = field(default_factory=ClearMot)  # over every decision's frame
    truth_frames: ThinnedSeries[TruthFrame] = field(default_factory=ThinnedSeries)
    joints: ThinnedSeries[tuple[float, dict[str, float]]] = field(
        default_factory=ThinnedSeries)
    focus: list[tuple[float, str | None]] = field(default_factory=list)  # when it changed
    # who was in some camera's view, each time that changed (frame times)
    in_view: list[tuple[float, frozenset[str]]] = field(default_factory=list)
    first_eye_command: dict[str, float] = field(default_factory=dict)
    utterances: list[tuple[float, str]] = field(default_factory=list)
    command_peak_rad: dict[str, float] = field(default_factory=dict)  # max |gaze command|
    # the gaze camera's angle off the attended person's true face, per cycle once the gaze
    # has had SETTLE_S to get there, and whether that person was walking then
    gaze_error: ThinnedSeries[tuple[float, bool]] = field(default_factory=ThinnedSeries)
    # the arms' and the face's readings every cycle (blinks are short), for joints.png
    body_joints: ThinnedSeries[tuple[float, dict[str, float]]] = field(
        default_factory=ThinnedSeries)
    # at each decision while pointing: where the arm points (PointingSample)
    pointing: ThinnedSeries[PointingSample] = field(default_factory=ThinnedSeries)
    asked: list[tuple[float, str]] = field(default_factory=list)  # the world's ask events
    face: dict[str, int] | None = None  # the face's counts at the end (None: face off)
    # every cycle's readings and command, as the log has them (``replay`` measures the same)
    smoothness: SmoothnessMeter = field(default_factory=SmoothnessMeter)

    def saw(self, t_s: float, names: frozenset[str]) -> None:
        """The people in some camera's view in the frames taken at ``t_s``."""
        if not self.in_view or self.in_view[-1][1] != names:
            self.in_view.append((t_s, names))

    @property
    def first_visible(self) -> dict[str, float]:
        """When each person was first in some camera's view (a change ``in_view`` records)."""
        out: dict[str, float] = {}
        for t_s, names in self.in_view:
            for name in names:
                out.setdefault(name, t_s)
        return out


@dataclass(frozen=True)
class PointingSample:
    """The arm while explaining ``exhibit``: its shoulder and upper arm's unit direction
    (global frame) and the angle between that and the direction to the exhibit."""

    stamp_s: float
    exhibit: str
    arm: str
    shoulder_m: tuple[float, float, float]
    direction: tuple[float, float, float]
    exhibit_m: tuple[float, float, float]
    aim_error_rad: float
