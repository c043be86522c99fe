"""The closed loop over real DDS, on loopback only: tb3rl-sim-robot and tb3rl-drive in two processes.

The fixtures set ``CYCLONEDDS_URI`` to interface ``lo``, multicast off, peer 127.0.0.1 (and each test its
own domain id), so no packet leaves the machine.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

from tb3rl.bridge.config import DdsConfig, ReplayConfig
from tb3rl.bridge.dds import network_uri
from tb3rl.bridge.drive import replay
from tb3rl.bridge.recording import OBSERVATION_TOPIC, Q_VALUES_TOPIC, read_bag

from .helpers import TINY_RUN, compose_run
from .test_pipeline import ROOT


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A policy trained in the test (a few hundred frames: it need not be good to prove the transport)."""
    from tb3rl.training.job import train_job

    run = tmp_path_factory.mktemp("policy")
    train_job(compose_run(TINY_RUN, run_dir=run))
    return run / "checkpoint.pt"


@pytest.fixture
def loopback() -> dict[str, str]:
    return {**os.environ, "CYCLONEDDS_URI": network_uri(DdsConfig()), "PYTHONUNBUFFERED": "1"}


def _start(program: str, args: list[str], env: dict[str, str], log: Path) -> subprocess.Popen:
    handle = log.open("w")
    return subprocess.Popen(
        [sys.executable, str(ROOT / "launch" / program), *args], env=env, stdout=handle, stderr=handle
    )


def _bag(folder: Path) -> list[tuple[str, float, object]]:
    return list(read_bag(folder / "bag"))


def test_a_drive_closes_the_loop_with_the_simulated_robot_and_replays_exactly(
    tmp_path: Path, checkpoint: Path, loopback: dict[str, str]
) -> None:
    robot = _start(
        "sim_robot.py",
        ["world=first", "real_time_factor=0", "max_seconds=30", "dds.domain_id=11", f"hydra.run.dir={tmp_path}/robot"],
        loopback,
        tmp_path / "robot.log",
    )
    try:
        drive = subprocess.run(
            [
                sys.executable,
                str(ROOT / "launch" / "drive.py"),
                f"checkpoint={checkpoint}",
                "goal=[1.5,1.5]",
                "use_sim_time=true",
                "exit_when_done=true",
                "max_seconds=8",
                "dds.domain_id=11",
                f"hydra.run.dir={tmp_path}/drive",
            ],
            env=loopback,
            capture_output=True,
            text=True,
            timeout=120,
        )
    finally:
        robot.send_signal(signal.SIGINT)
        robot.wait(timeout=30)
    assert drive.returncode == 0, drive.stderr[-2000:]
    summary = json.loads((tmp_path / "drive" / "drive.json").read_text())
    assert summary["policy_steps"] >= 10, summary
    messages = _bag(tmp_path / "drive")
    topics = {topic for topic, _, _ in messages}
    assert {"/scan", "/odom", "/cmd_vel", "/goal_pose", OBSERVATION_TOPIC, Q_VALUES_TOPIC} <= topics
    poses = [(m.pose.pose.position.x, m.pose.pose.position.y) for t, _, m in messages if t == "/odom"]
    assert np.hypot(*np.subtract(poses[-1], poses[0])) > 0.3  # the robot moved under the policy's commands
    recorded = [int(np.argmax(m.data)) for t, _, m in messages if t == Q_VALUES_TOPIC]
    cfg = OmegaConf.structured(ReplayConfig(bag=str(tmp_path / "drive" / "bag"), checkpoint=str(checkpoint)))
    (tmp_path / "replay").mkdir()
    replayed = [row["action"] for row in replay(cfg, tmp_path / "replay") if row["action"] is not None]
    assert replayed == recorded


def test_stale_scans_stop_the_robot_within_one_period_and_ctrl_c_sends_a_stop(
    tmp_path: Path, checkpoint: Path, loopback: dict[str, str]
) -> None:
    robot = _start(
        "sim_robot.py",
        ["world=first", "dds.domain_id=12", f"hydra.run.dir={tmp_path}/robot"],
        loopback,
        tmp_path / "robot.log",
    )
    drive = _start(
        "drive.py",
        [f"checkpoint={checkpoint}", "goal=[1.5,1.5]", "dds.domain_id=12", f"hydra.run.dir={tmp_path}/drive"],
        loopback,
        tmp_path / "drive.log",
    )
    try:
        deadline = time.monotonic() + 60
        while "goal [1.500, 1.500]" not in (tmp_path / "drive.log").read_text() and time.monotonic() < deadline:
            time.sleep(0.2)
        time.sleep(3.0)  # driving in real time
    finally:
        robot.kill()  # the scans stop at once
        robot.wait(timeout=30)
    time.sleep(1.5)
    drive.send_signal(signal.SIGINT)
    assert drive.wait(timeout=30) == 0, (tmp_path / "drive.log").read_text()[-2000:]
    messages = _bag(tmp_path / "drive")
    last_scan = max(t for topic, t, _ in messages if topic == "/scan")
    commands = [(t, m.linear.x, m.angular.z) for topic, t, m in messages if topic == "/cmd_vel"]
    moving = [t for t, linear, _ in commands if linear > 0]
    assert moving and max(moving) <= last_scan + 0.05  # no policy step once the scans stopped
    stops = [t for t, linear, angular in commands if t > last_scan and linear == angular == 0]
    assert stops and stops[0] - last_scan <= 0.3 + 0.2 + 0.05  # stale after 1.5 periods, checked every period
    assert commands[-1][1:] == (0.0, 0.0)
    assert json.loads((tmp_path / "drive" / "drive.json").read_text())["ended_by"] == "interrupted"


def test_malformed_messages_are_one_line_and_a_stop_never_a_crash(
    tmp_path: Path, checkpoint: Path, loopback: dict[str, str]
) -> None:
    from tb3rl.bridge import messages as m
    from tb3rl.bridge.dds import SENSOR_QOS, Participant

    drive = _start(
        "drive.py",
        [f"checkpoint={checkpoint}", "dds.domain_id=13", f"hydra.run.dir={tmp_path}/drive"],
        loopback,
        tmp_path / "drive.log",
    )
    node = Participant(DdsConfig(domain_id=13))
    scans, odoms = node.writer("scan", m.LaserScan, **SENSOR_QOS), node.writer("odom", m.Odometry)
    goals = node.writer("goal_pose", m.PoseStamped)
    bad_goal = m.PoseStamped(pose=m.Pose(position=m.Point(x=float("nan"))))
    bad_odom = m.Odometry(pose=m.PoseWithCovariance(pose=m.Pose(orientation=m.Quaternion(w=0.0))))
    bad_scan = m.LaserScan(angle_increment=0.0174533, range_min=0.12, range_max=3.5, ranges=[1.0] * 720)
    try:
        deadline, log = time.monotonic() + 60, ""
        while not all(kind in log for kind in ("goal:", "odom:", "scan:")) and time.monotonic() < deadline:
            for writer, message in ((goals, bad_goal), (odoms, bad_odom), (scans, bad_scan)):
                writer.write(message)
            time.sleep(0.2)
            log = (tmp_path / "drive.log").read_text()
        assert drive.poll() is None, log[-2000:]  # still running
    finally:
        drive.send_signal(signal.SIGINT)
        assert drive.wait(timeout=30) == 0
    log = (tmp_path / "drive.log").read_text()
    for kind in ("goal: expected two finite numbers", "odom: expected a finite position", "scan: 720 rays"):
        lines = [line for line in log.splitlines() if kind in line]
        assert lines and all("stopping until a good one arrives" in line for line in lines), kind
    assert "Traceback" not in log


def test_without_the_robot_extra_the_drive_is_one_line_naming_it(tmp_path: Path) -> None:
    code = (
        "import sys; sys.modules['cyclonedds'] = None; "
        "sys.argv = ['tb3rl-drive', 'checkpoint=x.pt', 'goal=[1,0]', 'hydra.run.dir=" + str(tmp_path) + "']; "
        "from tb3rl.apps import drive; drive()"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 1
    assert result.stderr.strip().splitlines()[-1] == (
        "error: the ROS 2 bridge needs the robot extra: pip install 'tb3rl[robot]' (cyclonedds)"
    )


def test_an_onnx_export_drives_as_its_checkpoint_and_torchscript_is_refused(tmp_path: Path, checkpoint: Path) -> None:
    from tb3rl.bridge.policy import policy_from_checkpoint, policy_from_export
    from tb3rl.errors import UserInputError
    from tb3rl.export import export_policy

    from_checkpoint, contract = policy_from_checkpoint(checkpoint)
    export_policy(checkpoint, tmp_path / "onnx", "onnx")
    from_export, exported = policy_from_export(tmp_path / "onnx")
    assert exported == contract  # policy.json carries the whole contract, frames included
    observations = np.random.default_rng(0).uniform(0.1, 2.5, size=(50, 26)).astype(np.float32)
    for observation in observations:
        (q_a, action_a), (q_b, action_b) = from_checkpoint(observation), from_export(observation)
        assert action_a == action_b and np.allclose(q_a, q_b, atol=1e-5)
    export_policy(checkpoint, tmp_path / "script", "torchscript")
    with pytest.raises(UserInputError, match="TorchScript archive holds code"):
        policy_from_export(tmp_path / "script")


@pytest.mark.slow
def test_a_trained_first_world_policy_reaches_every_test_goal_in_real_time(tmp_path: Path, loopback: dict) -> None:
    """make run's policy (300 episodes of DDQN), the paper's four test goals once each on the wall clock."""
    from tb3rl.training.job import train_job

    train_job(compose_run(["train.progress=false"], run_dir=tmp_path / "policy"))
    robot = _start(
        "sim_robot.py",
        ["world=first", "dds.domain_id=14", f"hydra.run.dir={tmp_path}/robot"],
        loopback,
        tmp_path / "r.log",
    )
    try:
        args = [f"checkpoint={tmp_path}/policy/checkpoint.pt", "protocol=first", "trials_per_goal=1", "record=false"]
        args += ["dds.domain_id=14", f"hydra.run.dir={tmp_path}/drive"]
        drive = subprocess.run(
            [sys.executable, str(ROOT / "launch" / "drive.py"), *args],
            env=loopback,
            capture_output=True,
            text=True,
            timeout=600,
        )
    finally:
        robot.terminate()
        robot.wait(timeout=30)
    assert drive.returncode == 0, drive.stderr[-2000:]
    outcomes = [t["outcome"] for t in json.loads((tmp_path / "drive" / "protocol.json").read_text())["trial_outcomes"]]
    assert outcomes == ["success"] * 4
