"""Wiring of the gaze controller into the hardware loop: a loop controller callback."""

from __future__ import annotations

from collections.abc import Callable, Sequence

from config import RobotConfig
from gaze.gaze_controller import GazeCommand, GazeController
from hardware.joints import ActuatorTable, JointCommand, JointStatus
from hardware.loop import LoopState

TargetSource = Callable[[float], "Sequence[float] | None"]


class GazeDrive:
    """Each cycle: joint readings from the newest status, a gaze target from ``target_at``,
    the gaze controller's actuator targets; all other actuators keep their last targets."""

    def __init__(self, cfg: RobotConfig, target_at: TargetSource,
                 compliance: float | None = None) -> None:
        self.cfg = cfg
        self.table = ActuatorTable.from_config(cfg)
        self.gaze = GazeController(cfg)
        self.target_at = target_at
        self.compliance = cfg.board.compliance if compliance is None else compliance
        self._index = [self.table.index(a) for a in self.gaze.actuators]
        self.last: GazeCommand | None = None
        self._compliances = (self.compliance,) * self.table.size
        self._readings: tuple[JointStatus | None, dict[str, float]] = (None, {})

    def readings_of(self, status: JointStatus) -> dict[str, float]:
        """``status``'s positions by actuator name, made once per status (the drive and its
        subclass read them in the same cycle; nobody changes them)."""
        seen, readings = self._readings
        if seen is not status:
            readings = dict(zip(self.table.names, status.positions_rad))
            self._readings = (status, readings)
        return readings

    def __call__(self, state: LoopState) -> JointCommand | None:
        if state.status is None:
            return None
        readings = self.readings_of(state.status)
        cmd = self.gaze.step(readings, self.target_at(state.stamp_s))
        self.last = cmd
        targets = list(state.last_sent.targets_rad)
        for k, value in zip(self._index, cmd.targets_rad):
            targets[k] = value
        return JointCommand(tuple(targets), self._compliances)
