"""Eq. 3-5 of the paper for one chain: a gradient step on tracking error plus discomfort.

Each period and each enabled joint k of a chain:

    dE/dx_k = U'(x_k) U(x_k) - theta          (Eq. 3; theta: the chain's tracking error)
    x_k    <- clamp(x_k + sat(v_max_k dt, -dE/dx_k * eta / I_k), -b_k, b_k)   (Eq. 5)

The step is a pure function of the joint angles x_k and the error. Which angles: Eq. 5 is an
update of the joint *targets*, and a servo bus reads back late (each reading is the command of
one to four cycles before). Stepping from the readings makes the cycles whose readings lag by
the same amount form separate sequences (with two cycles of lag, even and odd cycles each
settle on their own share-out of the gaze: the joints buzz at half the loop rate). So x_k is
the controller's own last target, and a reading replaces it only where it lies outside the
range of the recent targets by more than a tolerance: a servo held back by its limit, by
compliance or by a collision, or a robot that is somewhere else after a reconnect
(``estimate_positions``). The small controller class remembers the recent targets and holds
the last safe ones when an input is not finite.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

from gaze.chain import ChainParams
from gaze.discomfort import gradient_term

# targets remembered: a reading may be the command of up to this many cycles before (the
# loop's cycle and a reading latency of up to three cycles)
RECENT_TARGETS = 4
READING_TOLERANCE_RAD = 0.02


@dataclass(frozen=True)
class ChainCommand:
    """Joint targets for one chain; ``held`` is set when an input was refused."""

    targets_rad: tuple[float, ...]
    held: bool = False
    reason: str = ""


def clamp_to_limit(x: float, limit_rad: float | None) -> float:
    """``x`` clamped to [-limit, limit]; a joint without a limit (None) is left as it is."""
    if limit_rad is None:
        return x
    return min(max(x, -limit_rad), limit_rad)


def step_targets(p: ChainParams, positions_rad: Sequence[float], error_rad: float) -> list[float]:
    """Eq. 5 for finite inputs: the next target of every joint (disabled joints hold)."""
    out = []
    use_u = p.use_discomfort
    for k in range(p.size):
        x = positions_rad[k]
        b = p.limits_rad[k]
        if not p.enabled[k]:
            out.append(clamp_to_limit(x, b))
            continue
        grad = (gradient_term(x, p.a, b, p.x_lin_rad[k]) if use_u else 0.0) - error_rad
        step = -grad * p.gains[k]
        vmax = p.max_step_rad[k]
        if step > vmax:
            step = vmax
        elif step < -vmax:
            step = -vmax
        out.append(clamp_to_limit(x + step, b))
    return out


def estimate_positions(readings_rad: Sequence[float],
                       recent_targets_rad: Sequence[Sequence[float]],
                       tolerance_rad: float = READING_TOLERANCE_RAD) -> list[float]:
    """The x_k Eq. 5 steps from: the last target (``recent_targets_rad[-1]``) of each joint
    whose reading lies within ``tolerance_rad`` of the range of its recent targets (it is on
    its way, only read back late), the reading of any other joint (held back: trust it).
    With no recent targets (the first cycle), the readings."""
    if not recent_targets_rad:
        return list(readings_rad)
    last = recent_targets_rad[-1]
    n = len(readings_rad)
    if any(len(t) < n for t in recent_targets_rad):  # a joint without recent targets
        raise IndexError(f"recent targets for fewer than the {n} joints read")
    # each joint's recent targets as one column (the same values in the same order; a
    # longer target's extra entries are not read)
    return [lastk if min(col) - tolerance_rad <= reading <= max(col) + tolerance_rad
            else reading
            for reading, col, lastk in zip(readings_rad, zip(*recent_targets_rad), last)]


class ChainController:
    """One chain's controller: Eq. 5 each period, holding the last safe targets on bad input.

    ``step`` takes the joint angles to step from; ``estimate`` turns (lagging) readings into
    those angles from the targets of the last ``recent_targets`` periods (as many as a reading
    may be old)."""

    def __init__(self, params: ChainParams, initial_rad: Sequence[float] | None = None,
                 tolerance_rad: float = READING_TOLERANCE_RAD,
                 max_step_change_rad: float | None = None,
                 recent_targets: int = RECENT_TARGETS) -> None:
        self.params = params
        # the step of a period differs from the one before by at most this (an acceleration
        # limit times the period squared; None: none, as in the paper's experiments)
        self.max_step_change_rad = max_step_change_rad
        self._last_step = (0.0,) * params.size
        start = [0.0] * params.size if initial_rad is None else list(initial_rad)
        self._last = tuple(clamp_to_limit(x, b) for x, b in zip(start, params.limits_rad))
        self.tolerance_rad = tolerance_rad
        self._recent: deque[tuple[float, ...]] = deque(maxlen=max(1, recent_targets))
        self.refused = 0
        self.trusted_readings = 0  # joint-periods that stepped from a reading, not the target

    @property
    def last_targets_rad(self) -> tuple[float, ...]:
        return self._last

    def estimate(self, readings_rad: Sequence[float]) -> list[float]:
        """The angles to step from for these readings (see ``estimate_positions``); a reading
        that is not finite is passed on (``step`` refuses it)."""
        if not self._recent:  # the first period: the readings, which later ones may repeat
            x = list(readings_rad)
            if all(math.isfinite(v) for v in x):
                self._recent.append(tuple(x))
            return x
        x = estimate_positions(readings_rad, self._recent, self.tolerance_rad)
        self.trusted_readings += sum(1 for a, b in zip(x, self._last) if a != b)
        return x

    def hold(self, reason: str) -> ChainCommand:
        """Refuse this period's input: the last safe targets again."""
        self.refused += 1
        self._last_step = (0.0,) * self.params.size
        self._recent.append(self._last)
        return ChainCommand(self._last, True, reason)

    def step(self, positions_rad: Sequence[float], error_rad: float) -> ChainCommand:
        """Targets for the next period from the joint angles x_k (``estimate``) and the error."""
        if len(positions_rad) != self.params.size:
            raise ValueError(f"expected {self.params.size} readings, got {len(positions_rad)}")
        if not math.isfinite(error_rad):
            return self.hold("tracking error not finite")
        if not all(math.isfinite(x) for x in positions_rad):
            return self.hold("joint reading not finite")
        targets = tuple(step_targets(self.params, positions_rad, error_rad))
        if self.max_step_change_rad is not None:
            targets = self._limit_acceleration(positions_rad, targets)
        self._last_step = tuple(t - x for t, x in zip(targets, positions_rad))
        self._last = targets
        self._recent.append(targets)
        return ChainCommand(targets)

    def _limit_acceleration(self, x: Sequence[float], targets: tuple[float, ...]
                            ) -> tuple[float, ...]:
        """Each joint's step kept within ``max_step_change_rad`` of its previous step, so a
        new target starts the joints smoothly instead of with a jump in speed."""
        a = self.max_step_change_rad
        out = []
        for k, (xk, tk) in enumerate(zip(x, targets)):
            prev = self._last_step[k]
            step = min(max(tk - xk, prev - a), prev + a)
            out.append(clamp_to_limit(xk + step, self.params.limits_rad[k]))
        return tuple(out)
