"""Every valve command passes here before it reaches a valve (simulated or real).

- A non-finite or wrong-length command is rejected and counted by reason; a valid one is clamped to
  [A_vmin, A_vmax] (:func:`sava_ros.plant.step.validate_command`, the single implementation).
- Watchdog: when no valid command has arrived for ``command_timeout`` seconds the valves go to the
  fail-safe opening (default: the passive opening, which is the tuned passive design), and return to the
  commanded areas as soon as valid commands come back. Unlike a forward-command controller, a command is
  never held forever.
- Emergency stop: forces the fail-safe opening until it is reset.
- A command stamped more than ``FUTURE_STAMP_TOLERANCE_S`` ahead of the receiver's clock is refused and
  counted (``rejected_future stamp``): a bad clock or a forgery, whose negative latency would poison the
  latency statistics.

Times are seconds on whatever clock the owner uses (sim time in lockstep, wall time on hardware).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from sava_ros.contract import VALVE_ENTRIES, JointArrays, unpack_command
from sava_ros.errors import CommandRejectedError, ParameterError
from sava_ros.files import quote, shorten
from sava_ros.models import sava as hyd
from sava_ros.models.params import PlantParams
from sava_ros.plant.step import validate_command
from sava_ros.timebase import FUTURE_STAMP_TOLERANCE_S, s_from_ns


class GuardState(StrEnum):
    WAITING = "waiting"  # no valid command yet: fail-safe
    OK = "ok"
    TIMEOUT = "timeout"  # watchdog fired: fail-safe
    ESTOP = "estop"  # emergency stop: fail-safe until reset


@dataclass(frozen=True)
class GuardStatus:
    state: GuardState
    accepted: int
    rejected: dict[str, int] = field(default_factory=dict)
    clamped: int = 0
    timeouts: int = 0
    last_reason: str = ""
    command_age: float = float("inf")  # s since the last valid command

    def diagnostics(self) -> dict[str, object]:
        """The guard's /diagnostics values, the same for the plant and the valve driver."""
        return {
            "commands_accepted": self.accepted,
            "commands_clamped": self.clamped,
            "watchdog_timeouts": self.timeouts,
            "guard_state": self.state.value,
            **{f"rejected_{reason}": n for reason, n in sorted(self.rejected.items())},
        }

    def problem(self) -> tuple[str, str] | None:
        """(level, message) when the valves are not under command (fail-safe), else None."""
        if self.state in (GuardState.TIMEOUT, GuardState.ESTOP):
            return "error", f"{self.state.value}: valves at the fail-safe opening"
        if self.state is GuardState.WAITING:
            return "warn", "no valid command yet: valves at the fail-safe opening"
        return None


class CommandGuard:
    """Checks, clamps, times out and e-stops valve commands (see the module doc)."""

    def __init__(
        self, params: PlantParams, *, command_timeout: float, failsafe_areas: Sequence[float] | None = None
    ) -> None:
        if not command_timeout > 0:
            raise ParameterError("command_timeout", f"must be > 0 s, got {quote(command_timeout)}")
        self.params = params
        self.command_timeout = float(command_timeout)
        fs = hyd.passive_areas(params) if failsafe_areas is None else failsafe_areas
        try:
            self.failsafe = validate_command(fs, params)
        except CommandRejectedError as err:
            raise ParameterError("failsafe_areas", str(err)) from err
        self._areas = self.failsafe.copy()
        self._last_valid_t: float | None = None
        self._estop = False
        self._accepted = 0
        self._clamped = 0
        self._timeouts = 0
        self._rejected: Counter[str] = Counter()
        self._last_reason = ""
        self._timed_out = False

    @staticmethod
    def from_the_future(stamp_s: float, t: float) -> bool:
        """Whether a command stamped ``stamp_s`` is beyond ``FUTURE_STAMP_TOLERANCE_S`` ahead of the
        receiver's clock ``t``: such a command is refused, and kept out of the latency statistics (its
        "latency" would be negative)."""
        return not stamp_s - t <= FUTURE_STAMP_TOLERANCE_S  # a NaN stamp is refused too

    def submit(self, areas: Sequence[float] | np.ndarray, t: float, *, stamp_s: float | None = None) -> bool:
        """Offer a command at time ``t`` (stamped ``stamp_s`` on the same clock, when known); returns whether
        it was accepted (possibly clamped)."""
        if stamp_s is not None and self.from_the_future(stamp_s, t):
            return self._reject(
                CommandRejectedError(
                    f"valve command stamped {stamp_s - t:.6g} s ahead of this clock (tolerance "
                    f"{FUTURE_STAMP_TOLERANCE_S:g} s); check the sender's clock",
                    reason="future stamp",
                )
            )
        try:
            clamped = validate_command(areas, self.params)
        except CommandRejectedError as err:
            return self._reject(err)
        if not np.array_equal(clamped, np.asarray(areas, dtype=float)):
            self._clamped += 1
        self._areas = clamped
        self._last_valid_t = t
        self._accepted += 1
        return True

    def submit_command(self, msg: JointArrays, t: float) -> bool:
        """Offer a /sava/valve_cmd message: entries are matched by name; a message whose arrays do not match
        its names, or that lacks a valve, is rejected (never completed with a guess)."""
        if len(msg.position) != len(msg.names):
            return self._reject(
                CommandRejectedError(
                    f"valve command has {len(msg.names)} names but {len(msg.position)} positions", reason="wrong length"
                )
            )
        missing = [v for v in VALVE_ENTRIES if v not in msg.names]
        if missing:
            return self._reject(
                CommandRejectedError(
                    f"valve command lacks {', '.join(missing)} (has {shorten(', '.join(msg.names)) or 'no entries'})",
                    reason="missing entry",
                )
            )
        return self.submit(unpack_command(msg), t, stamp_s=s_from_ns(msg.stamp_ns))

    def _reject(self, err: CommandRejectedError) -> bool:
        self._rejected[err.reason] += 1
        self._last_reason = str(err)
        return False

    def state(self, t: float) -> GuardState:
        if self._estop:
            return GuardState.ESTOP
        if self._last_valid_t is None:
            return GuardState.WAITING
        if t - self._last_valid_t > self.command_timeout:
            return GuardState.TIMEOUT
        return GuardState.OK

    def output(self, t: float) -> np.ndarray:
        """The areas the valves must have at time ``t`` (a copy)."""
        st = self.state(t)
        if st is GuardState.TIMEOUT and not self._timed_out:
            self._timeouts += 1
        self._timed_out = st is GuardState.TIMEOUT
        return (self._areas if st is GuardState.OK else self.failsafe).copy()

    def estop(self, active: bool) -> None:
        self._estop = bool(active)

    def status(self, t: float) -> GuardStatus:
        age = float("inf") if self._last_valid_t is None else t - self._last_valid_t
        return GuardStatus(
            state=self.state(t),
            accepted=self._accepted,
            rejected=dict(self._rejected),
            clamped=self._clamped,
            timeouts=self._timeouts,
            last_reason=self._last_reason,
            command_age=age,
        )
