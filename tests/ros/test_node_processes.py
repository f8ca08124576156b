"""Real node processes in private DDS domains: transport, isolation, clean errors, parameter overrides."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from sava_ros.graph.domain import allocate_domain
from sava_ros.graph.launcher import NodeSpec
from sava_ros.nodes.runtime import TEARDOWN_TIMEOUT_S
from tests.ros.ros_support import DISCOVERY_TIMEOUT_S, PROCESS_TIMEOUT_S, helper_argv, run_helper, wait_for

pytestmark = pytest.mark.ros


def heard(graph, name: str) -> list[str]:
    return [line for line in graph.tail(name) if line.startswith("HEARD ")]


def params_of(proc) -> dict:
    lines = [line for line in proc.stdout.splitlines() if line.startswith("PARAMS ")]
    assert proc.returncode == 0, proc.stderr
    assert len(lines) == 1, proc.stdout
    return json.loads(lines[0].removeprefix("PARAMS "))


def test_cross_process_pubsub_in_isolated_domain(launch) -> None:
    graph = launch([NodeSpec("talker", helper_argv("talker")), NodeSpec("listener", helper_argv("listener"))])
    assert wait_for(lambda: len(heard(graph, "listener")) >= 3), graph.tail("listener")
    graph.check()
    _, names, counter, stamp = heard(graph, "listener")[-1].split()
    assert names == "a,b"
    assert int(float(counter)) == int(stamp)  # the stamp travelled exactly through time_msg/stamp_ns


def test_two_domains_do_not_hear_each_other(launch, ros_domain) -> None:
    with allocate_domain() as other:
        assert other.domain_id != ros_domain.domain_id
        graph = launch(
            [
                NodeSpec("talker", helper_argv("talker")),
                NodeSpec("listener_same", helper_argv("listener")),
                NodeSpec("listener_other", helper_argv("listener"), env=other.env()),
            ]
        )
        # The same-domain listener is the control: once it has heard plenty, the other one, started at the
        # same moment, has had as long to discover the talker.
        assert wait_for(lambda: len(heard(graph, "listener_same")) >= 20), graph.tail("listener_same")
        graph.check()
        assert heard(graph, "listener_other") == []


def test_sigint_stops_a_spinning_node_with_exit_0(launch) -> None:
    graph = launch([NodeSpec("talker", helper_argv("talker")), NodeSpec("listener", helper_argv("listener"))])
    assert wait_for(lambda: bool(heard(graph, "listener")))
    codes = graph.stop()
    assert codes == {"talker": 0, "listener": 0}


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_ends_the_run_through_the_runtime_with_exit_0_and_a_summary(tmp_path, sig) -> None:
    summary = tmp_path / "talker.json"
    proc = subprocess.Popen(
        helper_argv("rt", params={"summary_path": str(summary)}),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=dict(os.environ),
    )
    try:
        time.sleep(3.0)  # running: publishing every 50 ms
        t0 = time.monotonic()
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=PROCESS_TIMEOUT_S)
        elapsed = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert elapsed < TEARDOWN_TIMEOUT_S + 1.0  # the loop's waits are bounded: the signal ends it at once
    assert "Traceback" not in out + err
    doc = json.loads(summary.read_text())
    assert doc["ending"] == f"signal {sig.name}" and doc["sent"]["/sava/state"] >= 20


def test_a_bug_in_the_loop_keeps_its_traceback_and_exits_1() -> None:
    proc = run_helper("buggy")
    assert proc.returncode == 1
    assert "Traceback" in proc.stderr and "index arithmetic went wrong" in proc.stderr


def test_real_time_options_report_what_was_refused_and_the_node_runs_on(tmp_path) -> None:
    summary = tmp_path / "rt.json"
    proc = subprocess.Popen(
        helper_argv("rt", params={"summary_path": str(summary), "rt.cpus": [4095], "rt.freeze_gc": True}),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=dict(os.environ),
    )
    try:
        time.sleep(3.0)
        proc.send_signal(signal.SIGINT)
        _out, err = proc.communicate(timeout=PROCESS_TIMEOUT_S)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    refused = [ln for ln in err.splitlines() if "real-time option refused" in ln]
    assert len(refused) == 1 and "CPUs [4095] are not available" in refused[0], err
    doc = json.loads(summary.read_text())
    assert "gc frozen" in doc["runtime"]["rt_applied"] and "4095" in doc["runtime"]["rt_refused"]
    assert doc["sent"]["/sava/state"] >= 20  # it ran on without the refused option


def test_parameter_services_are_served_by_the_loop(launch, rclpy_context) -> None:
    """What `ros2 param get /talker use_sim_time` does in a real Jazzy install."""
    import rclpy
    from rcl_interfaces.srv import GetParameters

    graph = launch([NodeSpec("talker", helper_argv("talker"))])
    node = rclpy.create_node("param_client", context=rclpy_context)
    try:
        client = node.create_client(GetParameters, "/talker/get_parameters")
        assert client.wait_for_service(timeout_sec=DISCOVERY_TIMEOUT_S)
        future = client.call_async(GetParameters.Request(names=["use_sim_time"]))
        from rclpy.executors import SingleThreadedExecutor

        exe = SingleThreadedExecutor(context=rclpy_context)
        exe.add_node(node)
        exe.spin_until_future_complete(future, timeout_sec=DISCOVERY_TIMEOUT_S)
        graph.check()
        assert future.done() and future.result().values[0].bool_value is False
    finally:
        node.destroy_node()


@pytest.mark.parametrize(
    ("override", "field"),
    [
        ({"vehicle.m_s": 0.0}, "vehicle.m_s"),  # rejected by the dataclass __post_init__
        ({"vehicle.m_s": -1.0}, "vehicle.m_s"),  # rejected by the descriptor's range
        ({"vehicle.m_s": 5}, "vehicle.m_s"),  # integer for a double
        ({"kind": "foo"}, "kind"),  # not an enum value
        ({"steps": 0}, "steps"),  # outside the integer range
    ],
)
def test_bad_parameter_exits_2_with_one_clear_line(override: dict, field: str) -> None:
    proc = run_helper("params", params=override)
    assert proc.returncode == 2
    output = proc.stdout + proc.stderr
    assert "Traceback" not in output
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    assert "[ERROR]" in lines[0] and f"bad parameter {field}" in lines[0] and f"-p {field}:=" in lines[0]
    assert "PARAMS" not in proc.stdout


@pytest.mark.parametrize(
    ("content", "reason"),
    # the node reads each --params-file through the project's bounded loader before rcl does (issue 15)
    [
        (None, "cannot read --params-file: not found"),
        ("/**:\n  ros__parameters:\n    vehicle: [1\n", "is not valid YAML"),
    ],
)
def test_unreadable_params_file_exits_2_with_one_line(tmp_path, content, reason) -> None:
    path = tmp_path / "params.yaml"
    if content is not None:
        path.write_text(content)
    proc = run_helper("params", params_files=[path])
    assert proc.returncode == 2
    assert "Traceback" not in proc.stdout + proc.stderr
    # rcl logs its own "[rcl]: Failed to parse global arguments" before rclpy raises; ours is the other one.
    lines = [line for line in proc.stderr.splitlines() if line.strip() and "] [rcl]: " not in line]
    assert len(lines) == 1 and reason in lines[0] and "fix the --ros-args" in lines[0], proc.stderr


def test_error_in_a_callback_exits_2_with_one_line() -> None:
    proc = run_helper("failing")
    assert proc.returncode == 2
    assert "Traceback" not in proc.stdout + proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "lost its serial port" in lines[0]


def test_defaults_without_overrides() -> None:
    assert params_of(run_helper("params")) == {
        "vehicle": {"m_s": 300.0, "k_t": 200000.0},
        "kind": "lumped",
        "label": "run",
        "steps": 10,
        "gains": [1.0, 2.0],
        "verbose": False,
    }


def test_p_overrides_reach_the_dataclass() -> None:
    got = params_of(
        run_helper(
            "params",
            params={"vehicle.m_s": 12.5, "kind": "iso", "label": "1", "gains": [3.0, 4.0], "verbose": True},
        )
    )
    assert got["vehicle"] == {"m_s": 12.5, "k_t": 200000.0}
    assert (got["kind"], got["label"], got["gains"], got["verbose"]) == ("iso", "1", [3.0, 4.0], True)


def test_params_file_reaches_the_dataclass_and_p_wins_over_it(tmp_path) -> None:
    path = tmp_path / "params.yaml"
    path.write_text(
        "/**:\n  ros__parameters:\n    vehicle:\n      m_s: 42.0\n      k_t: 1.5e5\n    steps: 7\n    kind: iso\n"
    )
    got = params_of(run_helper("params", params_files=[path]))
    assert got["vehicle"] == {"m_s": 42.0, "k_t": 150000.0}
    assert (got["steps"], got["kind"]) == (7, "iso")
    got = params_of(run_helper("params", params_files=[path], params={"steps": 9}))
    assert (got["steps"], got["vehicle"]["m_s"]) == (9, 42.0)


def test_domain_guard_is_active(ros_domain) -> None:
    assert os.environ["ROS_DOMAIN_ID"] == str(ros_domain.domain_id) != "0"
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert "ROS_LOCALHOST_ONLY" not in os.environ


def test_a_hung_ros_teardown_ends_the_finished_node_with_its_own_code() -> None:
    started = time.monotonic()
    proc = run_helper("hung_teardown")
    elapsed = time.monotonic() - started
    assert proc.returncode == 0 and "TEARDOWN" in proc.stdout
    assert f"ROS teardown did not finish within {TEARDOWN_TIMEOUT_S:g} s" in proc.stderr
    assert "in destroy_node" in proc.stderr  # the stack says where it hung
    assert elapsed < PROCESS_TIMEOUT_S - 5  # the deadline ended it, not the test's 60 s sleep


def test_a_teardown_hung_in_a_call_holding_the_gil_is_ended_by_the_watchdog() -> None:
    proc = run_helper("hung_teardown_gil")
    assert proc.returncode == 1  # faulthandler's exit: no Python code could run to choose a code
    assert "TEARDOWN" in proc.stdout and "in destroy_node" in proc.stderr
    assert "Timeout" in proc.stderr  # faulthandler's "Timeout (0:00:04)!" header


def test_what_a_node_owns_is_released_in_full_before_the_teardown_deadline() -> None:
    proc = run_helper("slow_release")  # release() takes 1.5 x the teardown deadline
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines().count("RELEASED 1") == 1 and "RELEASED 2" not in proc.stdout
    assert "ROS teardown did not finish" not in proc.stderr


def test_a_failed_release_exits_2_with_one_line() -> None:
    proc = run_helper("failing_release")
    assert proc.returncode == 2 and "Traceback" not in proc.stdout + proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "[slow_release]: error: no room" in lines[0] and "sava bag repair" in lines[0], lines


@pytest.mark.parametrize("module", ["plant", "controller", "road", "recorder", "valve_driver", "foxglove"])
def test_every_node_command_answers_help_without_starting_ros(module: str) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", f"sava_ros.nodes.{module}", "--help"],
        capture_output=True,
        text=True,
        timeout=PROCESS_TIMEOUT_S,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("usage: ") and "--ros-args" in proc.stdout.splitlines()[0]
    assert "summary_path = ''" in proc.stdout and "rt.priority = 0" in proc.stdout  # the parameters, with defaults
    assert "[INFO]" not in proc.stdout + proc.stderr  # no node was started


def test_a_mistyped_parameter_name_is_refused_with_the_nearest_valid_one() -> None:
    proc = run_helper("params", params={"vehicle.ms": 300.0})  # the helper declares vehicle.m_s
    assert proc.returncode == 2 and "Traceback" not in proc.stdout + proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "bad parameter vehicle.ms" in lines[0] and "did you mean 'vehicle.m_s'" in lines[0]
    ok = run_helper("params", params={"vehicle.m_s": 300.0, "duration": 5.0})  # another sava node's name is fine
    assert ok.returncode == 0, ok.stderr
