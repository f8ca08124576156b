"""Small nodes the ROS tests start as processes: ``python helper_node.py MODE --ros-args ...``.

They exercise the node runtime exactly as a real node module does (``LoopNode`` on ``run_node`` + dataclass
parameters + contract topics) without depending on the physics core.
"""

from __future__ import annotations

import ctypes
import dataclasses
import enum
import functools
import json
import sys
import time
from dataclasses import dataclass, field

from sensor_msgs.msg import JointState

from sava_ros.contract import STATE
from sava_ros.errors import ParameterError, SavaError
from sava_ros.nodes.messages import joint_arrays, joint_state
from sava_ros.nodes.params import declare_dataclass_parameters, read_dataclass_parameters
from sava_ros.nodes.runtime import TEARDOWN_TIMEOUT_S, LoopNode, run_node


class Mode(enum.Enum):
    LUMPED = "lumped"
    ISO = "iso"


@dataclass(frozen=True)
class Vehicle:
    m_s: float = field(default=300.0, metadata={"unit": "kg", "min": 0.0, "doc": "sprung mass"})
    k_t: float = field(default=2.0e5, metadata={"unit": "N/m", "min": 0.0})

    def __post_init__(self) -> None:
        if self.m_s <= 0.0:
            raise ParameterError("m_s", f"must be > 0 kg, got {self.m_s}")


@dataclass(frozen=True)
class DemoParams:
    vehicle: Vehicle = field(default_factory=Vehicle)
    kind: Mode = Mode.LUMPED
    label: str = "run"
    steps: int = field(default=10, metadata={"min": 1, "max": 1000})
    gains: tuple[float, ...] = (1.0, 2.0)
    verbose: bool = False


class ParamsNode(LoopNode):
    """Declares DemoParams, prints what it read as one JSON line, then ends its run."""

    def __init__(self, args: list[str] | None = None) -> None:
        super().__init__("params_node")
        declare_dataclass_parameters(self, DemoParams)
        params = read_dataclass_parameters(self, DemoParams)
        print("PARAMS " + json.dumps(dataclasses.asdict(params), default=lambda v: v.value), flush=True)
        self.every(1.0, self.finish, first_in_s=0.0)


class TalkerNode(LoopNode):
    """Publishes a JointState on the state topic every 50 ms, with a counter in position[0]."""

    def __init__(self, args: list[str] | None = None) -> None:
        super().__init__("talker")
        self.pub = self.add_publisher(STATE)
        self.n = 0
        self.every(0.05, self.tick)

    def tick(self) -> None:
        self.n += 1
        self.pub.publish(joint_state(["a", "b"], [float(self.n), 0.5], [], [], stamp_ns=self.n))


class ListenerNode(LoopNode):
    """Prints one ``HEARD`` line per JointState received on the state topic (a deserializing input)."""

    def __init__(self, args: list[str] | None = None) -> None:
        super().__init__("listener")
        self.add_input(STATE, self.on_msg, raw=False)

    def on_msg(self, msg: JointState, _info: dict[str, int]) -> None:
        names, pos, _vel, _eff, stamp = joint_arrays(msg)
        print(f"HEARD {','.join(names)} {pos[0]:g} {stamp}", flush=True)


class FailingNode(LoopNode):
    """Raises a SavaError from its housekeeping: run_node must end it with one line and code 2."""

    def __init__(self, args: list[str] | None = None) -> None:
        super().__init__("failing")
        self.every(0.05, self.tick)

    def tick(self) -> None:
        raise SavaError("valve driver lost its serial port; reconnect it and restart")


class BuggyNode(LoopNode):
    """A bug (not a SavaError) in its loop: the traceback stays, the exit code is 1."""

    def __init__(self, args: list[str] | None = None) -> None:
        super().__init__("buggy")
        self.every(0.05, self.tick)

    def tick(self) -> None:
        raise RuntimeError("index arithmetic went wrong")


class RtNode(TalkerNode):
    """A talker with real-time options from ``-p rt.*`` (the runtime applies them and says what it could not)."""

    def __init__(self, args: list[str] | None = None) -> None:
        super().__init__(args)
        from sava_ros.runconfig import NodeRunConfig

        declare_dataclass_parameters(self, NodeRunConfig)
        cfg = read_dataclass_parameters(self, NodeRunConfig)
        self.rt_options = cfg.rt.options()
        self.summary_path = cfg.summary_path


class HungTeardownNode(LoopNode):
    """Ends its run at once, then hangs in destroy_node: in a sleep (GIL released) or, with ``gil``, in a C
    call that holds the GIL (ctypes.PyDLL), as a hung DDS teardown might."""

    def __init__(self, args: list[str] | None = None, *, gil: bool = False) -> None:
        super().__init__("hung_teardown")
        self.gil = gil
        self.every(1.0, self.finish, first_in_s=0.0)

    def destroy_node(self) -> None:
        print("TEARDOWN", flush=True)
        if self.gil:
            ctypes.PyDLL(None).sleep(60)
        time.sleep(60)


class SlowReleaseNode(LoopNode):
    """Ends its run at once; its ``release()`` (a resource it owns) takes longer than the teardown deadline."""

    def __init__(self, args: list[str] | None = None) -> None:
        super().__init__("slow_release")
        self.released = 0
        self.every(1.0, self.finish, first_in_s=0.0)

    def release(self) -> None:
        time.sleep(1.5 * TEARDOWN_TIMEOUT_S)
        self.released += 1
        print(f"RELEASED {self.released}", flush=True)


class FailingReleaseNode(SlowReleaseNode):
    """Ends its run at once; freeing what it owns fails (as a bag's summary on a full disk would)."""

    def release(self) -> None:
        raise SavaError("no room to finish bags/run1; free space, then run `sava bag repair bags/run1`")


MODES = {
    "params": ParamsNode,
    "buggy": BuggyNode,
    "rt": RtNode,
    "talker": TalkerNode,
    "listener": ListenerNode,
    "failing": FailingNode,
    "slow_release": SlowReleaseNode,
    "failing_release": FailingReleaseNode,
    "hung_teardown": HungTeardownNode,
    "hung_teardown_gil": functools.partial(HungTeardownNode, gil=True),
}

if __name__ == "__main__":
    sys.exit(run_node(MODES[sys.argv[1]], sys.argv))  # the mode comes first, before --ros-args
