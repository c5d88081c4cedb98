"""deploy.Observer: the env's observation, from a robot's measurements, by the task's own code."""

import gymnasium as gym
import numpy as np
import pytest

import omni3_gym  # noqa: F401
from omni3_gym.deploy import Observer


@pytest.mark.parametrize("env_id", ["Omni3GoToPose-v0", "Omni3GoToPoseGoal-v0"])
def test_the_observer_gives_the_envs_observation_exactly(env_id):
    env, observer = gym.make(env_id), Observer(env_id)
    goal, start = [1.0, 0.5, 0.3], [0.1, -0.2, 0.5]
    obs, _ = env.reset(seed=3, options={"goal": goal, "pose": start})
    observer.reset(goal=goal, pose=start)
    rng = np.random.default_rng(0)
    for _ in range(50):
        obs, _, _, _, info = env.step(rng.uniform(-1, 1, 3))
        state = env.unwrapped._batch.state[0]
        mine = observer(state[:3], state[3:6], info["wheel_speed"])
        if isinstance(obs, dict):
            for key in obs:
                np.testing.assert_array_equal(mine[key], obs[key])
        else:
            np.testing.assert_array_equal(mine, obs)
    assert np.abs(state[3:6]).max() > 0.05  # the robot moved: velocities and wheel speeds were compared


@pytest.mark.parametrize("env_id", ["Omni3GoToPoseRealistic-v1", "Omni3GoToPoseGoalRealistic-v1"])
def test_the_observer_keeps_the_actions_sent_as_the_env_does(env_id):
    """With ``action_history`` the observation ends with the last actions sent: the observer keeps those given to
    ``twist`` and gives the env's observation (noise and delays off, which the observer leaves to the robot)."""
    exact = {"noise": None, "observation_delay": 0, "randomize": None}
    env, observer = gym.make(env_id, **exact), Observer(env_id, **exact)
    goal, start = [1.0, 0.5, 0.3], [0.1, -0.2, 0.5]
    obs, _ = env.reset(seed=3, options={"goal": goal, "pose": start})
    observer.reset(goal=goal, pose=start)
    first = observer(start, [0, 0, 0], [0, 0, 0])  # at rest: the episode's first observation, before any action
    part, own = (obs["observation"], first["observation"]) if isinstance(obs, dict) else (obs, first)
    np.testing.assert_array_equal(own, part)
    rng = np.random.default_rng(0)
    for _ in range(20):
        action = rng.uniform(-1.5, 1.5, 3)
        observer.twist(action)
        obs, _, _, _, info = env.step(action)
        state = env.unwrapped._batch.state[0]
        mine = observer(state[:3], state[3:6], info["wheel_speed"])
        part, own = (obs["observation"], mine["observation"]) if isinstance(obs, dict) else (obs, mine)
        np.testing.assert_array_equal(own, part)
    np.testing.assert_array_equal(part[-24:-21], np.clip(action, -1, 1).astype(np.float32))  # the last one first
    with pytest.raises(RuntimeError, match="observes its last 8 actions: give each action sent to twist"):
        observer(state[:3], state[3:6], info["wheel_speed"])


def test_the_observer_names_what_is_wrong():
    with pytest.raises(ValueError, match="path_following task, whose observation holds a path the env keeps"):
        Observer("Omni3PathFollowing-v0")
    with pytest.raises(ValueError, match="navigation task, whose observation holds a range scan of obstacles"):
        Observer("Omni3Navigation-v0")
    observer = Observer("Omni3GoToPoseRealistic-v0")
    with pytest.raises(RuntimeError, match="reset"):
        observer([0, 0, 0], [0, 0, 0], [0, 0, 0])
    observer.reset(goal=[1, 0, 0])
    with pytest.raises(ValueError, match="wheel_speeds must have 3 entries"):
        observer([0, 0, 0], [0, 0, 0], [0, 0])
    with pytest.raises(ValueError, match="velocity must be finite"):
        observer([0, 0, 0], [np.nan, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match="goal must be finite"):
        observer.reset(goal=[np.inf, 0, 0])
    with pytest.raises(ValueError, match=r"pose must hold real numbers \(3,\), got 'abc'"):
        observer("abc", [0, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match=r"action must hold real numbers \(3,\), got \[True, False, True\]"):
        observer.command([True, False, True])
    obs = observer([0, 0, 0], [0, 0, 0], [0, 0, 0])
    assert obs.shape == (12,) and obs.dtype == np.float32 and obs[0] == pytest.approx(1.0)  # goal 1 m ahead


def test_commands_and_twists_are_the_envs():
    env = gym.make("Omni3GoToPoseRealistic-v0", randomize=None, action_delay=0)
    observer = Observer("Omni3GoToPoseRealistic-v0", randomize=None, action_delay=0)
    env.reset(seed=0)
    batch = env.unwrapped._batch
    for action in ([0.3, -0.2, 0.5], [2.0, 0.0, -3.0]):  # the second beyond [-1, 1]: clipped alike
        env.step(np.array(action))
        np.testing.assert_array_equal(observer.command(action), batch.command[0])
    twist = observer.twist([0.5, -1.0, 2.0])
    from omni3_gym.params import Col

    row = batch.nominal_row
    np.testing.assert_allclose(twist, [0.5 * row[Col.max_body_speed], -row[Col.max_body_speed], row[Col.max_yaw_rate]])
    # the wheel setpoints of that twist, by eq. 2.4 (kinematics' own function)
    from omni3_gym.reference import kinematics

    np.testing.assert_allclose(
        observer.command([0.5, -1.0, 2.0]), kinematics.wheel_speeds_from_body(env.unwrapped.params, twist), atol=1e-12
    )
    with pytest.raises(ValueError, match="body_velocity drive"):
        Observer("Omni3GoToPose-v0").twist([0, 0, 0])


EXPORT_PAGE = __import__("pathlib").Path(__file__).resolve().parents[1] / "docs" / "export.md"


def _robot_loop_of_the_docs() -> str:
    """The first Python block of the export guide (docs/export.md): the loop that runs a policy on a robot."""
    section = EXPORT_PAGE.read_text()
    return section[section.index("```python") + len("```python") : section.index("```", section.index("```python") + 9)]


class _Robot:
    """A robot that reaches its goal after three control periods and records what it was sent."""

    def __init__(self) -> None:
        self.sent: list[tuple[str, tuple]] = []
        self.periods = 0

    def pose(self):
        return np.zeros(3)

    def velocity(self):
        return np.zeros(3)

    def wheel_speeds(self):
        return np.zeros(3)

    def at_goal(self):
        self.periods += 1
        return self.periods > 3

    def set_velocity(self, *twist):
        self.sent.append(("twist", twist))

    def set_wheel_commands(self, command):
        self.sent.append(("wheels", tuple(command)))


@pytest.mark.parametrize(("env_id", "sent"), [("Omni3GoToPoseRealistic-v0", "twist"), ("Omni3GoToPose-v0", "wheels")])
def test_the_export_guides_robot_loop_runs_a_body_velocity_and_a_torque_policy(env_id, sent, tmp_path, monkeypatch):
    """The export guide's loop as written, with this stand-in robot and a policy that always answers [0.5, 0, 0]: the
    realistic id's policy sends twists, the ideal id's torques."""
    import json

    import onnxruntime

    class Policy:
        def __init__(self, path):
            assert path == "policy.onnx"

        def run(self, names, feeds):
            assert names == ["action"] and feeds["observation"].dtype == np.float32
            return [np.array([[0.5, 0.0, 0.0]], dtype=np.float32)]

    monkeypatch.setattr(onnxruntime, "InferenceSession", Policy)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "policy.onnx.json").write_text(json.dumps({"env_id": env_id, "env_kwargs": {}}))
    robot = _Robot()
    exec(_robot_loop_of_the_docs(), {"robot": robot})
    kinds = [kind for kind, _ in robot.sent]
    assert kinds == [sent] * 3 + ["twist"]  # three control periods, then the stop
    first = np.array(robot.sent[0][1])
    expected = [0.4, 0.0, 0.0] if sent == "twist" else Observer(env_id).command([0.5, 0.0, 0.0])
    np.testing.assert_allclose(first, expected)
