"""``sava graph --rig sim|serial``: valve driver on a rig (the simulated one with sensor model 'rig', or the
fake serial device on a pty), estimator, controller on /sava/state_estimate and recorder, realtime in a
private DDS domain; the bag shows the loop closed and ``sava analyze`` reads it."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import os
import re
from pathlib import Path

import numpy as np
import pytest

from sava_ros.analysis.metrics import time_metric
from sava_ros.cli.main import main as sava
from sava_ros.cli.simulate import dropped_channels
from sava_ros.contract import CHANNELS, NS_PER_S, VALVE_ENTRIES, JointArrays
from sava_ros.control.registry import make_controller
from sava_ros.estimation.kalman import KalmanEstimator
from sava_ros.hardware.fake_device import FakeDeviceThread
from sava_ros.hardware.sim_backend import SimBackend
from sava_ros.models.params import PlantParams
from sava_ros.road import make_road
from sava_ros.sim.simulate import EstimatedRun, simulate_estimated
from tests.integration.test_graph import recorded

pytestmark = pytest.mark.ros

DURATION_S = 3.0
#: Fractions of the recorded rig periods that must have an estimate, and a command fresh enough for the
#: driver's watchdog (stamp within its command_timeout of 5 ms). Estimates: 1.000 in every run (the chain
#: waits for its subscribers, the estimator takes every sample). Commands: 0.98 at load 2.2, 0.70 at load
#: 2.6 on this shared 2-core machine: four Python processes at 1 kHz need ~1.3 cores, and the realtime
#: controller skips an estimate older than its max_state_age and answers only the newest. The bound says
#: the loop is closed most of the time, not that it keeps 1 kHz on a busy machine (a late node loses
#: periods, it does not slow the rig down).
ESTIMATE_FRACTION = 0.95
COMMANDED_FRACTION = 0.5
COMMAND_TIMEOUT_NS = 5_000_000
#: The same on the serial rig, where the fake device is one more 1 kHz Python loop: measured 0.93 at load
#: 7.9, 0.50 at load 11.1 (the device then fell to 63 % of its rate and sent in bursts).
SERIAL_COMMANDED_FRACTION = 0.25
#: Issue 11's acceptance: the rig's seat-acceleration reductions within this many points of the offline
#: closed loop (``sava simulate --estimator kalman``) of the same case, road and duration ...
POINTS = 2.0
#: ... judged only when the realtime loop answered this share of the periods: a period the controller did
#: not answer holds the previous command (then the fail-safe opening), which the offline loop never does
#: (measured: 4.4 points off on the peak with 83 % answered at load 6). The analysis itself is checked
#: exactly, whatever the load, against the rig replayed with the areas its valves reported.
ANSWERED_FOR_ACCEPTANCE = 0.98
#: Sensor latency of the 'rig' sensor model [samples]: sample k reports the state after period k - 2's areas.
AREA_FEEDBACK_DELAY = 2


def run_sava(args: list[str]) -> tuple[int, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = sava(args)
    return code, out.getvalue() + err.getvalue()


def loop_closed(bag: Path) -> tuple[float, float, int, list[JointArrays]]:
    """(share of samples with their estimate, share with a command fresh for the driver's watchdog after the
    first periods, commands, the samples) of a rig bag."""
    states = recorded(bag, "/sava/state")
    estimates = recorded(bag, "/sava/state_estimate")
    commands = recorded(bag, "/sava/valve_cmd")
    assert all(np.all(np.isnan(s.position[:3])) for s in states)  # the rig measures no absolute position
    assert all(np.all(np.isfinite(e.position)) and np.all(np.isfinite(e.velocity)) for e in estimates)
    state_stamps = np.array([s.stamp_ns for s in states])
    est_stamps = {e.stamp_ns for e in estimates}
    cmd_stamps = np.array(sorted(c.stamp_ns for c in commands))
    has_estimate = float(np.mean([t in est_stamps for t in state_stamps]))
    k = np.searchsorted(cmd_stamps, state_stamps, side="right") - 1  # newest command answering a state <= t
    fresh = (k >= 0) & (state_stamps - cmd_stamps[np.maximum(k, 0)] <= COMMAND_TIMEOUT_NS)
    return has_estimate, float(np.mean(fresh[len(fresh) // 20 :])), len(commands), states


@pytest.fixture(scope="module")
def rig_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """One ``sava graph --rig sim`` run on the swell (TEST 1, Lyapunov, case 4), recorded."""
    bag = tmp_path_factory.mktemp("rig") / "rig"
    args = ["graph", "--rig", "sim", "--duration", str(DURATION_S), "--road", "swell", "--bag", str(bag)]
    code, out = run_sava([*args, "--quiet"])
    assert code == 0, out
    return bag, out


def test_rig_sim_graph_records_an_estimate_and_a_command_per_period(rig_run: tuple[Path, str]) -> None:
    bag, out = rig_run
    assert "rig run: 3000 valve writes" in out and "healthy True" in out, out
    has_estimate, commanded, n_commands, states = loop_closed(bag)
    print(f"estimate per period {has_estimate:.3f}, commanded {commanded:.3f}, {n_commands} commands")
    assert len(states) >= 0.95 * DURATION_S * 1000, len(states)
    assert has_estimate >= ESTIMATE_FRACTION and commanded >= COMMANDED_FRACTION, (has_estimate, commanded)
    stamps = [s.stamp_ns for s in states]
    assert (stamps[-1] - stamps[0]) / NS_PER_S >= 0.95 * DURATION_S  # realtime: the wall clock


def offline(case: str) -> EstimatedRun:
    """``sava simulate --road swell --duration 3 --case CASE --estimator kalman``: the same loop offline."""
    params = PlantParams()
    return simulate_estimated(
        params,
        make_road("swell", duration=DURATION_S),
        make_controller("lyapunov", params, case),
        duration=DURATION_S,
        estimator=KalmanEstimator(params),
        sensors=dropped_channels(params, (), seed=0),
    )


def measured_seat(run: EstimatedRun) -> tuple[float, float]:
    """Seat acceleration peak and RMS of an offline run as its rig's accelerometer measured it."""
    view = dataclasses.replace(run.result, measured={"a_a": run.samples[:, CHANNELS.index("acc_seat")]})
    m = time_metric(view, "a_a", (0.0, 4.0))
    return m.peak, m.rms


def test_analyze_reads_the_rig_bag(rig_run: tuple[Path, str], tmp_path: Path) -> None:
    bag, _ = rig_run
    code, out = run_sava(["analyze", str(bag), "--out", str(tmp_path / "out")])
    assert code == 0, out
    run = json.loads((tmp_path / "out" / "results.json").read_text())["runs"][0]
    assert run["rig"] == "sim" and run["road"] == "swell" and run["case"] == 4 and run["states"] == 3001
    assert {"a_a", "stroke1", "stroke2", "dP1", "dP2"} <= set(run["measured"])
    report = (tmp_path / "out" / "report.md").read_text()
    assert "## Rig runs: what was measured, what estimated" in report and "rig `sim`" in report

    # exact: the simulated rig replayed with the areas its valves reported gives the samples in the bag,
    # so the figures are the rig's measurement on the period grid, whatever the host stamps did
    states = recorded(bag, "/sava/state")
    areas = np.array([[s.position[s.names.index(v)] for v in VALVE_ENTRIES] for s in states])
    rig = SimBackend(PlantParams(), road="swell", duration=DURATION_S, seed=0, sensor_model="rig")
    rig.open()
    samples = [rig.read_sample(0.0)]
    for a in areas[AREA_FEEDBACK_DELAY:]:
        rig.write_areas(a, 0.0)
        samples.append(rig.read_sample(0.0))
    replayed = np.array([s.acceleration[0] for s in samples])  # type: ignore[union-attr]
    acc = np.array([s.effort[s.names.index("seat")] for s in states])
    assert len(replayed) == len(states) - 1  # the last sample's areas are reported after the run
    np.testing.assert_allclose(acc[:-1], replayed, rtol=1e-12, atol=1e-12)
    assert run["seat_peak"] == pytest.approx(float(np.abs(acc).max()), rel=1e-9)
    assert run["seat_rms"] == pytest.approx(float(np.sqrt(np.mean(acc**2))), rel=1e-9)

    # issue 11's acceptance: the reductions against the passive case within POINTS of the offline loop's.
    # The passive reference is the offline one: a passive rig holds the passive opening whether or not its
    # commands arrive (it is the fail-safe one), so its run is the offline passive run.
    base_peak, base_rms = measured_seat(offline("passive"))
    off_peak, off_rms = measured_seat(offline("both"))
    rig_red = (100 * (1 - run["seat_peak"] / base_peak), 100 * (1 - run["seat_rms"] / base_rms))
    off_red = (100 * (1 - off_peak / base_peak), 100 * (1 - off_rms / base_rms))
    command_stamps = {c.stamp_ns for c in recorded(bag, "/sava/valve_cmd")}
    answered = float(np.mean([s.stamp_ns in command_stamps for s in states]))
    figures = (
        f"seat peak / RMS reduction: rig {rig_red[0]:.1f} / {rig_red[1]:.1f} %, offline {off_red[0]:.1f} / "
        f"{off_red[1]:.1f} %; periods answered {answered:.3f}; load {os.getloadavg()[0]:.1f}"
    )
    print(figures)
    if answered < ANSWERED_FOR_ACCEPTANCE:
        pytest.skip(f"the realtime loop answered too few periods for the acceptance comparison: {figures}")
    assert abs(rig_red[0] - off_red[0]) <= POINTS and abs(rig_red[1] - off_red[1]) <= POINTS, figures


def test_rig_serial_graph_against_the_fake_device(tmp_path: Path) -> None:
    """The same chain on the serial backend, the fake device (1 kHz, sensor model 'rig') on a pty."""
    bag = tmp_path / "serial"
    with FakeDeviceThread(sample_rate_hz=1000, sensor_model="rig", road="white-noise", command_timeout_ms=100) as dev:
        args = ["graph", "--rig", "serial", "--device", dev.port, "--duration", str(DURATION_S), "--bag", str(bag)]
        code, out = run_sava([*args, "--quiet"])
        sent = dev.device.samples_sent
    assert code == 0, out
    assert "rig run: 3000 valve writes" in out and "healthy True" in out, out
    has_estimate, commanded, n_commands, states = loop_closed(bag)
    print(
        f"serial: {len(states)} samples recorded ({sent} sent by the device in all), estimate per period "
        f"{has_estimate:.3f}, commanded {commanded:.3f}, {n_commands} commands; load {os.getloadavg()[0]:.1f}"
    )
    # the device samples on its own clock (a Python thread here), so how many samples 3 s give depends on
    # the load (3013 at load 7.9, 1892 at 11.1: not asserted); the bag must hold those the driver published
    published = int(re.search(r"valve writes, (\d+) samples", out).group(1))  # type: ignore[union-attr]
    assert published > 0 and len(states) >= 0.95 * published, (len(states), published)
    assert has_estimate >= ESTIMATE_FRACTION and commanded >= SERIAL_COMMANDED_FRACTION, (has_estimate, commanded)
    code, out = run_sava(["analyze", str(bag), "--out", str(tmp_path / "out")])
    assert code == 0, out
    run = json.loads((tmp_path / "out" / "results.json").read_text())["runs"][0]
    assert run["rig"] == "serial" and "a_a" in run["measured"] and run["seat_rms"] > 0


def test_rig_sim_refuses_lockstep_in_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert sava(["graph", "--rig", "sim", "--mode", "lockstep", "--duration", "0.1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "realtime only" in err[0], err


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["--rig", "serial"], "--device PATH"),
        (["--device", "/dev/ttyACM0"], "add --rig serial"),
        (["--rig", "sim", "--device", "/dev/ttyACM0"], "add --rig serial"),
    ],
)
def test_serial_rig_options_are_checked_in_one_line(
    args: list[str], says: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert sava(["graph", *args, "--duration", "0.1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0], err
