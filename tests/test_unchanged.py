"""The registered ids with default arguments, bit for bit as they were before drives, latency and noise.

The ideal ids' fixture was recorded at commit 561ada4 by ``tests/fixtures/record_rollouts.py``; these tests run the
same recorder on today's code and require every array to be identical.
"""

import numpy as np
import pytest

from tests.fixtures import record_every_id as later_recorder
from tests.fixtures import record_rollouts as recorder

FIXTURE = np.load(recorder.OUT)


def assert_arrays_identical(prefix: str, arrays: dict) -> None:
    expected = sorted(k[len(prefix) :] for k in FIXTURE.files if k.startswith(prefix))
    # every recorded array is there and identical; an info key an earlier test's SB3 machinery adds
    # to the goal-conditioned env's info in the same process ("TimeLimit.truncated") is not physics
    missing = sorted(set(expected) - set(arrays))
    assert not missing, missing
    assert set(arrays) - set(expected) <= {"info/TimeLimit.truncated"}
    for key in expected:
        np.testing.assert_array_equal(arrays[key], FIXTURE[prefix + key], err_msg=prefix + key, strict=True)


# at 561ada4 an episode's limit was counted in steps, whatever dt; it is now in seconds (10 s, 60 s, 4 s),
# so a variant with another dt asks for the old step count explicitly
STEPS_AT_561ADA4 = {"Omni3GoToPose-v0": 500, "Omni3PathFollowing-v0": 3000, "Omni3GoToPoseGoal-v0": 200}
RECORDED_IDS = tuple(STEPS_AT_561ADA4)  # the ids that existed at 561ada4


@pytest.mark.parametrize("variant", sorted(recorder.VARIANTS))
@pytest.mark.parametrize("env_id", RECORDED_IDS)
def test_single_env_rollouts_are_bit_identical(env_id, variant):
    kwargs = dict(recorder.VARIANTS[variant])
    if "dt" in kwargs:
        kwargs["time_limit"] = STEPS_AT_561ADA4[env_id] * kwargs["dt"]
    arrays = recorder.single_rollout(env_id, kwargs, seed=3)
    assert_arrays_identical(f"single/{env_id}/{variant}/", arrays)


@pytest.mark.parametrize("env_id", RECORDED_IDS)
def test_vector_env_rollouts_are_bit_identical(env_id):
    assert_arrays_identical(f"vector/{env_id}/", recorder.vector_rollout(env_id, seed=11))


@pytest.mark.parametrize("env_id", RECORDED_IDS)
def test_baseline_controller_is_bit_identical(env_id):
    assert_arrays_identical(f"baseline/{env_id}/", recorder.baseline_rollout(env_id, seed=5))


def test_simulator_rollouts_are_bit_identical_for_every_friction_law_and_integrator():
    assert_arrays_identical("simulator/", recorder.simulator_rollouts())


# every other id (the realistic ones and navigation), recorded at 9d729c3 by ``tests/fixtures/record_every_id.py``
LATER_FIXTURE = np.load(later_recorder.OUT)


def assert_later_arrays_identical(prefix: str, arrays: dict) -> None:
    expected = sorted(k[len(prefix) :] for k in LATER_FIXTURE.files if k.startswith(prefix))
    assert expected, prefix
    missing = sorted(set(expected) - set(arrays))
    assert not missing, missing
    assert set(arrays) - set(expected) <= {"info/TimeLimit.truncated"}
    for key in expected:
        np.testing.assert_array_equal(arrays[key], LATER_FIXTURE[prefix + key], err_msg=prefix + key, strict=True)


@pytest.mark.parametrize("env_id", later_recorder.IDS)
def test_every_other_id_is_bit_identical(env_id):
    assert_later_arrays_identical(f"single/{env_id}/", recorder.single_rollout(env_id, {}, seed=3))
    assert_later_arrays_identical(f"vector/{env_id}/", recorder.vector_rollout(env_id, seed=11))
    assert_later_arrays_identical(f"baseline/{env_id}/", recorder.baseline_rollout(env_id, seed=5))
