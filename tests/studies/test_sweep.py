"""The sweep on the engine: identical rows for any number of workers or an external cluster, a killed
worker, resume after an interrupt, and rows that hold the analysis metrics of the point's runs."""

from __future__ import annotations

import json
import os
import signal
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import psutil
import pytest

from sava_ros.analysis.metrics import comfort, time_metric, tyre_force_rms
from sava_ros.control.registry import make_controller
from sava_ros.errors import StudyError
from sava_ros.road import make_road
from sava_ros.sim.simulate import simulate
from sava_ros.studies.engine import Engine, open_engine
from sava_ros.studies.spec import SweepSpec, parse_spec
from sava_ros.studies.sweep import METRICS, ROWS, batch_size, read_rows, run_batch, run_sweep

from .conftest import TINY


def same(frame: pd.DataFrame, reference: pd.DataFrame) -> None:
    pd.testing.assert_frame_equal(frame, reference, check_exact=True)


def test_rows_hold_the_analysis_metrics_of_the_point(tiny_spec: SweepSpec) -> None:
    pt = tiny_spec.points()[4]
    (row,) = run_batch([pt])
    params = pt.plant()
    road = make_road("white-noise", speed_kmh=50.0, duration=0.5, seed=3)
    run = simulate(params, road, make_controller("lyapunov", params, "both"), duration=0.5)
    passive = simulate(params, road, make_controller("passive", params, "passive"), duration=0.5)
    assert row["seat_rms"] == time_metric(run, "a_a").rms
    assert row["wk_rms"] == comfort(run, "a_a").wk_rms
    assert row["tyre_rms"] == tyre_force_rms(run)
    assert row["seat_rms_reduction"] == pytest.approx(100 * (1 - row["seat_rms"] / time_metric(passive, "a_a").rms))
    assert row["error"] == "" and set(METRICS) <= set(row)
    assert row["fluid.beta"] == 1.0e9 and row["sava.A_vmin_ratio"] == 0.4


def test_a_passive_point_has_zero_reductions() -> None:
    s = parse_spec({"base": {"duration": 0.5}, "axes": {"case": ["passive", "both"]}})
    passive, both = run_batch(s.points())
    assert [passive[f"{m}_reduction"] for m in ("seat_peak", "seat_rms", "wk_rms", "vdv")] == [0.0] * 4
    assert passive["tyre_rms_change"] == 0.0 and passive["switching_seat"] == 0.0
    assert both["wk_rms_reduction"] > 0  # the controller improves comfort at this point


def test_batching_changes_no_row(tiny_spec: SweepSpec, reference: pd.DataFrame) -> None:
    from sava_ros.studies.sweep import rows_frame

    same(rows_frame(run_batch(tiny_spec.points())), reference)


def test_automatic_batch_size() -> None:
    assert batch_size(64, 2, 1.0) == 8  # 4 tasks per worker
    assert batch_size(3, 2, 1.0) == 1
    assert batch_size(10_000, 2, 100.0) == 20  # capped at MAX_BATCH_SIM_S of simulated time
    assert batch_size(64, 2, 1.0, requested=5) == 5


def test_one_worker_two_workers_identical(tmp_path: Path, tiny_spec: SweepSpec, reference: pd.DataFrame) -> None:
    with open_engine(workers=1) as engine:
        one = run_sweep(tiny_spec, tmp_path / "one", engine, report=False)
    assert one.ran == 6 and one.tasks == 3  # 4 tasks per worker: batches of 2
    same(one.frame, reference)
    same(pd.read_parquet(tmp_path / "one" / "results.parquet"), reference)
    csv = pd.read_csv(tmp_path / "one" / "results.csv", keep_default_na=False)
    np.testing.assert_allclose(csv["wk_rms"], reference["wk_rms"], rtol=1e-15)


def test_two_workers_identical_and_report(
    tmp_path: Path, tiny_spec: SweepSpec, reference: pd.DataFrame, engine2: Engine
) -> None:
    assert engine2.n_workers == 2
    res = run_sweep(tiny_spec, tmp_path, engine2)
    same(res.frame, reference)
    names = {p.name for p in res.paths}
    assert {"results.parquet", "results.csv", "report.md", "main_effects.png", "heat_map.png", "pareto.png"} <= names
    report = (tmp_path / "report.md").read_text()
    assert "6 points (grid design) over sava.A_vmin_ratio, fluid.beta" in report
    assert "## Pareto front" in report


def test_external_scheduler_and_workers_identical(
    tmp_path: Path, tiny_spec: SweepSpec, reference: pd.DataFrame, external_cluster: tuple[str, Any]
) -> None:
    address, procs = external_cluster
    with open_engine(scheduler=address) as engine:
        assert engine.n_workers == 2
        res = run_sweep(tiny_spec, tmp_path, engine, report=False)
    same(res.frame, reference)
    assert all(p.poll() is None for p in procs)  # the cluster outlives the client


def test_unreachable_scheduler_is_one_clear_error() -> None:
    from .conftest import free_port

    address = f"tcp://127.0.0.1:{free_port()}"
    with (
        pytest.raises(StudyError, match="cannot reach the Dask scheduler"),
        open_engine(scheduler=address, connect_timeout=1.0),
    ):
        pass


def test_a_killed_worker_does_not_lose_the_sweep(tmp_path: Path) -> None:
    spec = parse_spec({**TINY, "batch": 1})
    reference_rows = [row for pt in spec.points() for row in run_batch([pt])]
    lost: list[str] = []
    with open_engine(workers=2) as engine:
        pids = engine.client.run(os.getpid)

        def kill_one(_rows: list[dict[str, Any]]) -> None:
            busy = {addr: keys for addr, keys in engine.client.processing().items() if keys}
            if not lost and busy:  # kill a worker in the middle of a task: that task must run again
                addr, keys = next(iter(busy.items()))
                os.kill(pids[addr], signal.SIGKILL)
                lost.extend(keys)

        res = run_sweep(spec, tmp_path, engine, on_rows=kill_one, report=False)
        assert set(engine.client.run(os.getpid).values()) != set(pids.values())  # the nanny restarted it
    assert lost and res.ran == 6
    from sava_ros.studies.sweep import rows_frame

    same(res.frame, rows_frame(reference_rows))
    assert not any(psutil.pid_exists(p) and psutil.Process(p).status() != "zombie" for p in pids.values())


def test_resume_after_an_interrupt(tmp_path: Path, reference: pd.DataFrame, engine2: Engine) -> None:
    spec = parse_spec({**TINY, "batch": 1})
    seen: list[int] = []

    def stop(rows: list[dict[str, Any]]) -> None:
        seen.extend(r["point"] for r in rows)
        if len(seen) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, tmp_path, engine2, on_rows=stop, report=False)
    assert sorted(read_rows(tmp_path / ROWS)) == sorted(seen)
    with pytest.raises(StudyError, match="pass --resume"):
        run_sweep(spec, tmp_path, engine2)
    with (tmp_path / ROWS).open("a") as f:  # a kill in the middle of a write
        f.write('{"point": 5, "seat_pe')
    res = run_sweep(spec, tmp_path, engine2, resume=True, report=False)
    assert res.ran == 6 - len(seen)
    same(res.frame, reference)
    assert len((tmp_path / ROWS).read_text().splitlines()) == 6
    again = run_sweep(spec, tmp_path, engine2, resume=True, report=False)
    assert again.ran == 0 and again.tasks == 0


def test_resume_refuses_another_spec(tmp_path: Path, tiny_spec: SweepSpec, engine2: Engine) -> None:
    run_sweep(tiny_spec, tmp_path, engine2, report=False)
    other = parse_spec({**TINY, "base": {**TINY["base"], "seed": 4}})
    with pytest.raises(StudyError, match="another spec"):
        run_sweep(other, tmp_path, engine2, resume=True)
    with pytest.raises(StudyError, match="no sweep to resume"):
        run_sweep(tiny_spec, tmp_path / "empty", engine2, resume=True)
    batched = parse_spec({**TINY, "batch": 4})  # the batch size decides no row, so it may change
    assert run_sweep(batched, tmp_path, engine2, resume=True, report=False).ran == 0


def test_a_failing_point_keeps_the_sweep(monkeypatch: pytest.MonkeyPatch, tiny_spec: SweepSpec) -> None:
    from sava_ros.errors import SimulationError
    from sava_ros.studies import sweep

    real = sweep._simulate

    def flaky(pt):  # type: ignore[no-untyped-def]
        if dict(pt.parameters).get("fluid.beta") == 2.0e9 and pt.controller == "lyapunov":
            raise SimulationError("the state became non-finite near t = 0.1 s")
        return real(pt)

    monkeypatch.setattr(sweep, "_simulate", flaky)
    rows = run_batch(tiny_spec.points())
    bad = [r for r in rows if r["error"]]
    assert [r["point"] for r in bad] == [2, 5]
    assert bad[0]["error"].startswith("SimulationError: the state became non-finite")
    assert all(np.isnan(bad[0][m]) for m in METRICS)


def test_cli_sweep_end_to_end(tmp_path: Path) -> None:
    import yaml

    spec = tmp_path / "spec.yaml"
    spec.write_text(yaml.safe_dump({**TINY, "axes": {"case": ["seat", "both"]}}))
    exe = Path(os.sys.executable).with_name("sava")
    proc = subprocess.run(
        [str(exe), "sweep", str(spec), "--out", str(tmp_path / "o"), "--workers", "1"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert "wrote 2 rows" in proc.stdout and proc.stderr == ""  # no bar and no logs off a terminal
    frame = pd.read_parquet(tmp_path / "o" / "results.parquet")
    assert list(frame["case"]) == ["seat", "both"]
    rows = [json.loads(line) for line in (tmp_path / "o" / ROWS).read_text().splitlines()]
    assert sorted(r["point"] for r in rows) == [0, 1]


def test_ctrl_c_stops_the_cli_and_resume_finishes(tmp_path: Path) -> None:
    """A real SIGINT to the command's process group (what Ctrl-C sends): exit 130 with the resume hint,
    no process left behind, the finished rows kept; --resume completes the same rows."""
    import time

    import yaml

    doc = {
        **TINY,
        "base": {**TINY["base"], "duration": 20.0},
        "axes": {"fluid.beta": [0.5e9 + i * 1e8 for i in range(16)]},
    }
    doc["batch"] = 1
    spec_file = tmp_path / "spec.yaml"
    spec_file.write_text(yaml.safe_dump(doc))
    out = tmp_path / "o"
    exe = str(Path(os.sys.executable).with_name("sava"))
    cmd = [exe, "sweep", str(spec_file), "--out", str(out), "--workers", "1", "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while not ((out / ROWS).exists() and (out / ROWS).read_text().count("\n") >= 1):
            assert proc.poll() is None and time.monotonic() < deadline, "the sweep did not start"
            time.sleep(0.02)
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 130, err
    assert "continue with --resume" in err
    kept = len(read_rows(out / ROWS))
    assert 1 <= kept < 16
    assert _group_gone(proc.pid, timeout=GONE_TIMEOUT_S)  # the local cluster's processes exit with it
    spec = parse_spec(doc)
    with open_engine(workers=1) as engine:
        res = run_sweep(spec, out, engine, resume=True, report=False)
    assert res.ran == 16 - kept
    from sava_ros.studies.sweep import rows_frame

    same(res.frame, rows_frame(run_batch(spec.points())))


#: An exiting worker may linger as a zombie until init reaps it.
GONE_TIMEOUT_S = 15.0


def _group_gone(pgid: int, timeout: float) -> bool:
    import time

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.1)
    return False
