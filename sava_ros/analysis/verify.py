"""Controller regression on a recorded run: does a freshly built controller answer the recorded states
with exactly the recorded valve commands?

Pure: the states of the bag go through ``make_controller(...).compute(t, x)`` with t = the state's stamp
[s] and x = ``unpack_state`` of the message, which is what the controller node does in lockstep, and the
result is compared bit for bit with the recorded ``/sava/valve_cmd`` of the same stamp. The same
comparison takes commands collected from the real node (``sava bag verify-controller --ros``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sava_ros.analysis.recorded import RecordedRun
from sava_ros.contract import s_from_ns
from sava_ros.control.base import Case, parse_case
from sava_ros.control.registry import CONTROLLERS, make_controller
from sava_ros.errors import SavaError


@dataclass(frozen=True)
class Mismatch:
    """The first state whose answer differs: its index, stamp, the recorded and the new command."""

    index: int
    stamp_ns: int
    expected: tuple[float, float] | None
    """The recorded command (seat, suspension) [m^2]; None when the bag has no answer to this state."""
    got: tuple[float, float] | None
    """The controller's command; None when it gave none (``--ros``: no answer arrived)."""

    def describe(self) -> str:
        def fmt(a: tuple[float, float] | None) -> str:
            return "no command" if a is None else f"[{a[0]!r}, {a[1]!r}]"

        return (
            f"state {self.index} (stamp {self.stamp_ns} ns = {s_from_ns(self.stamp_ns):.6f} s): "
            f"recorded {fmt(self.expected)}, got {fmt(self.got)}"
        )


@dataclass(frozen=True)
class Verification:
    """The outcome of a controller regression on one bag.

    Counts are of states: ``compared`` had a recorded answer, ``mismatches`` of those were answered
    differently, ``unanswered`` had none. In lockstep every state but the last must be answered, so an
    unanswered one fails the check (``missing``); in realtime the controller skips stale states by design
    (and its timer may answer one state twice), so unanswered states are only counted.
    """

    controller: str
    case: Case
    compared: int
    """States whose recorded answer was compared."""
    mismatch: Mismatch | None
    """The first failing state: a differing answer, or (lockstep) a state the bag holds no answer to."""
    mismatches: int
    """Compared states whose answer differs (at most ``compared``)."""
    unanswered: int
    """States the bag holds no command for (the last one may be cut off by the end of the recording)."""
    missing: int = 0
    """Lockstep: unanswered states other than the last (each is a failure); 0 in realtime."""

    @property
    def ok(self) -> bool:
        return self.mismatches == 0 and self.missing == 0 and self.compared > 0


def _pair(a: np.ndarray) -> tuple[float, float]:
    return (float(a[0]), float(a[1]))


def compare_commands(run: RecordedRun, got: Mapping[int, np.ndarray], *, controller: str, case: Case) -> Verification:
    """Compare the recorded answers of ``run`` with ``got`` (stamp [ns] -> areas) bit for bit.

    Lockstep: a state the bag has no answer to fails the check unless it is the last one (a recording may
    stop between a state and its command). Realtime: it is skipped (see :class:`Verification`).
    """
    lockstep = run.timing.mode == "lockstep"
    first: Mismatch | None = None
    mismatches = compared = missing = 0
    n = len(run.stamps_ns)
    for k in range(n):
        stamp = int(run.stamps_ns[k])
        new = got.get(stamp)
        if not run.answered[k]:
            if k == n - 1 or not lockstep:
                continue
            missing += 1
            expected = None
        else:
            compared += 1
            expected = run.result.cmd[k]
            if new is not None and np.asarray(new, dtype=np.float64).tobytes() == expected.tobytes():
                continue
            mismatches += 1
        if first is None:
            first = Mismatch(
                k,
                stamp,
                None if expected is None else _pair(expected),
                None if new is None else _pair(np.asarray(new, dtype=np.float64)),
            )
    unanswered = int(np.count_nonzero(~run.answered))
    return Verification(controller, case, compared, first, mismatches, unanswered, missing)


def compute_commands(
    run: RecordedRun, controller: str, case: Case | str | int, **options: Any
) -> dict[int, np.ndarray]:
    """The commands a fresh controller gives to the recorded states, in stamp order (stamp -> areas)."""
    ctrl = make_controller(controller, run.result.params, case, **options)
    ctrl.reset()
    return {
        int(s): np.asarray(ctrl.compute(s_from_ns(int(s)), x), dtype=np.float64)
        for s, x in zip(run.stamps_ns, run.result.x, strict=True)
    }


def verify_controller(
    run: RecordedRun, controller: str = "lyapunov", case: Case | str | int | None = None, **options: Any
) -> Verification:
    """Replay the states of ``run`` into a fresh ``controller`` (case: from the commands unless given)."""
    if controller not in CONTROLLERS:
        raise SavaError(f"unknown controller {controller!r}; choose one of {', '.join(CONTROLLERS)}")
    chosen = run.case if case is None else parse_case(case)
    if not run.answered.any():
        raise SavaError(f"bag {run.path} holds no /sava/valve_cmd answering its states: nothing to verify")
    got = compute_commands(run, controller, chosen, **options)
    return compare_commands(run, got, controller=controller, case=chosen)


def matching_controllers(run: RecordedRun, case: Case | str | int | None = None, *, exclude: str = "") -> list[str]:
    """Registered controllers (other than ``exclude``) that reproduce every recorded command: a hint for
    a bag recorded with another controller."""
    chosen = run.case if case is None else parse_case(case)
    return [name for name in CONTROLLERS if name != exclude and verify_controller(run, name, chosen).ok]


def describe(result: Verification, path: Path) -> str:
    """One line: the verdict, what was compared and the first failing state."""
    head = f"{path}: controller {result.controller}, case {result.case.value}"
    skipped = (
        f" ({result.unanswered} state(s) without a recorded command not compared)"
        if result.unanswered and not result.missing
        else ""
    )
    if result.ok:
        return f"{head}: all {result.compared} recorded commands reproduced bit for bit{skipped}"
    assert result.mismatch is not None
    parts = [f"{result.mismatches} of {result.compared} recorded commands differ"]
    if result.missing:
        parts.append(f"{result.missing} state(s) before the last have no recorded command")
    return f"{head}: {'; '.join(parts)}{skipped}; first at {result.mismatch.describe()}"
