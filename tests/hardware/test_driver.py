"""The valve-driver logic: guard in front of the backend, samples to /sava/state, diagnostics levels."""

from __future__ import annotations

import numpy as np

from sava_ros.contract import VALVE_ENTRIES, pack_command
from sava_ros.hardware import Fault, FaultCode
from sava_ros.hardware.driver import DriverLoop
from sava_ros.hardware.sim_backend import SimBackend
from sava_ros.models import sava as hyd
from sava_ros.models.params import PlantParams
from tests.hardware.user_backend import EchoBackend

TIMEOUT = 0.005  # s, the guard's command timeout in these tests
A = np.array([4.0e-6, 1.5e-5])


def test_commands_reach_the_simulated_rig_through_the_guard() -> None:
    params = PlantParams()
    with SimBackend(params) as sim:
        loop = DriverLoop(params, sim, command_timeout=TIMEOUT)
        (first,) = loop.poll()
        assert first.stamp_ns > 0 and loop.report(0.0)[0] == "warn"  # no command yet
        failsafe = np.array(hyd.passive_areas(params))
        np.testing.assert_array_equal(loop.write(0.0), failsafe)
        assert len(loop.poll()) == 1  # the simulated rig steps once per write
        # the commands below are stamped on the test's clock (0 s), as a real one is on the receiver's
        assert loop.offer_command(pack_command(A, 0), 0.001)
        np.testing.assert_array_equal(loop.write(0.002), A)
        (state,) = loop.poll()
        k = {n: i for i, n in enumerate(state.names)}
        np.testing.assert_array_equal([state.position[k[n]] for n in VALVE_ENTRIES], A)  # the plant's valves
        assert loop.report(0.002)[:2] == ("ok", "running")
        assert not loop.offer_command(pack_command(np.array([np.nan, 1e-5]), 0), 0.003)
        np.testing.assert_array_equal(loop.write(0.003), A)  # a rejected command changes nothing
        np.testing.assert_array_equal(loop.write(0.001 + 2 * TIMEOUT), failsafe)  # the watchdog
        level, message, values = loop.report(0.001 + 2 * TIMEOUT)
        assert level == "error" and message.startswith("timeout") and values["rejected_non-finite"] == 1
        assert values["writes"] == 4 and values["samples"] == 3 and values["backend_backend"] == "sim"
        loop.offer_command(pack_command(A, 0), 0.02)
        loop.estop(True)
        np.testing.assert_array_equal(loop.write(0.02), failsafe)
        assert loop.report(0.02)[0] == "error"


class FaultyEcho(EchoBackend):
    """The echo backend with faults to hand out, once each."""

    def __init__(self, faults: list[Fault]) -> None:
        super().__init__()
        self.pending = faults

    def faults(self) -> list[Fault]:
        out, self.pending = self.pending, []
        return out


def test_faults_set_the_level_of_the_next_report_only() -> None:
    params = PlantParams()
    backend = FaultyEcho([Fault.now(FaultCode.CORRUPT, "2 corrupt frames"), Fault.now(FaultCode.SILENCE, "quiet")])
    with backend:
        loop = DriverLoop(params, backend, command_timeout=1.0)
        loop.offer_command(pack_command(A, 0), 0.0)
        loop.write(0.0)
        (state,) = loop.poll()
        k = {n: i for i, n in enumerate(state.names)}
        np.testing.assert_array_equal([state.position[k[n]] for n in VALVE_ENTRIES], A)
        level, message, values = loop.report(0.1)
        assert (level, message) == ("error", "silence: quiet")
        assert values["faults_silence"] == 1 and values["faults_corrupt"] == 1
        backend.pending = [Fault.now(FaultCode.CORRUPT, "1 corrupt frame")]
        loop.poll()
        assert loop.report(0.2)[:2] == ("warn", "corrupt: 1 corrupt frame")
        assert loop.report(0.3)[:2] == ("ok", "running")


def test_the_backlog_before_the_run_is_dropped_not_published() -> None:
    params = PlantParams()
    with SimBackend(params) as sim:
        for _ in range(5):  # a device that sampled while the node waited for its subscribers
            sim.write_areas(A, 0.0)
        loop = DriverLoop(params, sim, command_timeout=TIMEOUT)
        assert loop.discard_backlog() == 6  # the t = 0 sample and five periods
        assert loop.poll() == [] and loop.samples == 0
        loop.write(0.0)
        assert len(loop.poll()) == 1 and loop.discard_backlog() == 0
