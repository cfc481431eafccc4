"""Success checks of a pick and the attempt budget of a run."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

from rgbsq.errors import ConfigError
from rgbsq.robot import gripper as grp


def held_after_close(knuckle_rad: float, min_held_gap: float) -> tuple[bool, float]:
    """(something is held, gap [m]) from the knuckle angle after closing: the fingers stopped
    on an object when the gap is above ``min_held_gap`` (a fully closed gripper is ~0 m)."""
    gap = float(grp.gap_from_knuckle(min(max(knuckle_rad, 0.0), grp.KNUCKLE_MAX_RAD)))
    return gap > min_held_gap, gap


def placed(target_before: int, target_after: int) -> bool:
    """The pick delivered an object when the target bin holds more objects than before."""
    return target_after > target_before


#: after the release, how long the target bin count may take to go up [s]: an object still
#: falling, rolling or sliding off a finger is not yet counted in the bin
PLACEMENT_SETTLE_S = 2.0

_T = TypeVar("_T")


def read_until(
    read: Callable[[], _T], done: Callable[[_T], bool], timeout_s: float, poll_s: float = 0.2
) -> _T:
    """Call ``read`` until ``done`` of its value holds or ``timeout_s`` [s] has passed (one
    read every ``poll_s``); the last value read."""
    deadline = time.monotonic() + timeout_s
    value = read()
    while not done(value) and time.monotonic() < deadline:
        time.sleep(poll_s)
        value = read()
    return value


@dataclass(frozen=True)
class Budget:
    """max_attempts: picks the arm may try in a run; max_rounds: planning rounds (attempts plus
    skipped / empty plans); max_consecutive_failures: stop after this many rounds in a row that
    delivered nothing; max_no_grasp_in_a_row: stop after this many planning rounds in a row that
    found no grasp and could not push either (nothing moved in between: with noise-free depth
    the answer repeats, a noisy camera's next image may differ; then a real cell would call its
    operator)."""

    max_attempts: int = 30
    max_rounds: int = 60
    max_consecutive_failures: int = 6
    max_no_grasp_in_a_row: int = 4

    def __post_init__(self) -> None:
        for name in (
            "max_attempts",
            "max_rounds",
            "max_consecutive_failures",
            "max_no_grasp_in_a_row",
        ):
            if not isinstance(getattr(self, name), int) or getattr(self, name) < 1:
                raise ConfigError(
                    f"Budget.{name} must be an integer >= 1, got {getattr(self, name)}"
                )


class RunState:
    """Counts of a run and the reason it stops (None while it goes on)."""

    def __init__(self, budget: Budget) -> None:
        self.budget = budget
        self.rounds = 0
        self.attempts = 0
        self.successes = 0
        self.consecutive_failures = 0
        self.no_grasp_in_a_row = 0
        self.done_reason: str | None = None

    def record(self, outcome: str) -> None:
        """Count one round with its PickRecord outcome."""
        self.rounds += 1
        if outcome in ("success", "failed"):
            self.attempts += 1
        if outcome == "success":
            self.successes += 1
            self.consecutive_failures = 0
        else:
            self.consecutive_failures += 1
        self.no_grasp_in_a_row = self.no_grasp_in_a_row + 1 if outcome == "no_grasp" else 0

    def finish(self, reason: str) -> None:
        if self.done_reason is None:
            self.done_reason = reason

    def stop_reason(self) -> str | None:
        """Why the run must stop now (a reason already set, or a budget spent), else None."""
        if self.done_reason is not None:
            return self.done_reason
        b = self.budget
        if self.attempts >= b.max_attempts:
            return f"attempt budget spent ({self.attempts}/{b.max_attempts})"
        if self.rounds >= b.max_rounds:
            return f"round budget spent ({self.rounds}/{b.max_rounds})"
        if self.consecutive_failures >= b.max_consecutive_failures:
            return f"{self.consecutive_failures} rounds in a row without a placed object"
        if self.no_grasp_in_a_row >= b.max_no_grasp_in_a_row:
            return (
                f"no grasp left: {self.no_grasp_in_a_row} planning rounds in a row found no "
                "grasp and no push"
            )
        return None

    def summary(self) -> dict:
        return {
            "rounds": self.rounds,
            "attempts": self.attempts,
            "successes": self.successes,
            "gsr": self.successes / self.attempts if self.attempts else None,
            "stop_reason": self.stop_reason(),
        }
