"""The estimator's message mapping: ChannelReader inverts state_from_sample; HeldAreas holds and expires."""

from __future__ import annotations

import numpy as np
import pytest

from sava_ros.contract import CHANNELS, STATE, STATE_ESTIMATE
from sava_ros.errors import ParameterError
from sava_ros.estimation.channels import ChannelReader, HeldAreas
from sava_ros.hardware.base import Sample, state_from_sample
from sava_ros.models.layout import ISO, LUMPED
from sava_ros.runconfig import ControllerRunConfig, EstimatorRunConfig


@pytest.mark.parametrize("layout", [LUMPED, ISO], ids=["lumped", "iso"])
def test_reader_inverts_state_from_sample(layout: object) -> None:
    values = np.arange(1.0, len(CHANNELS) + 1.0)
    values[CHANNELS.index("acc_seat")] = np.nan  # a channel the rig lacks stays NaN
    msg = state_from_sample(Sample.from_channels(values, t_device_ns=0, t_host_ns=0), layout)  # type: ignore[arg-type]
    got = ChannelReader(msg.names).read(msg.position, msg.velocity, msg.effort)
    want = values.copy()
    for k, c in enumerate(CHANNELS):  # a body the model has no entry for gives no acceleration
        if c.startswith("acc_") and c.removeprefix("acc_") not in msg.names:
            want[k] = np.nan
    np.testing.assert_array_equal(got, want)


def test_reader_by_name_and_restricted() -> None:
    values = np.arange(1.0, len(CHANNELS) + 1.0)
    msg = state_from_sample(Sample.from_channels(values, t_device_ns=0, t_host_ns=0), LUMPED)
    order = np.arange(len(msg.names))[::-1]
    names = tuple(msg.names[k] for k in order)
    use = ("stroke_seat", "dp_suspension")
    got = ChannelReader(names, use=use).read(msg.position[order], msg.velocity[order], msg.effort[order])
    want = np.where([c in use for c in CHANNELS], values, np.nan)
    np.testing.assert_array_equal(got, want)
    with pytest.raises(ValueError, match="unknown channel"):
        ChannelReader(names, use=("acc_roof",))


def test_held_areas_expire_to_the_failsafe() -> None:
    held = HeldAreas((1e-6, 2e-6), timeout=0.005)
    assert held.at(0.0) == (1e-6, 2e-6)
    assert held.offer(np.array([3e-6, 4e-6]), 1.000)
    assert not held.offer(np.array([np.nan, 4e-6]), 1.001)  # ignored: the previous one holds
    assert held.at(1.004) == (3e-6, 4e-6)
    assert held.at(1.006) == (1e-6, 2e-6) and held.stale == 1


def test_run_configs_refuse_unknown_names() -> None:
    assert ControllerRunConfig().state_topic == STATE.name
    assert ControllerRunConfig(state_topic=STATE_ESTIMATE.name).state_topic == STATE_ESTIMATE.name
    with pytest.raises(ParameterError, match="/sava/state_estimate"):
        ControllerRunConfig(state_topic="/sava/road")
    with pytest.raises(ParameterError, match="acc_seat"):
        EstimatorRunConfig(channels=("acc_roof",))
