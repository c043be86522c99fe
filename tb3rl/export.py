"""A trained greedy policy for a robot or another runtime: TorchScript or ONNX, weights only.

The file maps a batch of observations [B, inputs] (a frame of 24 lidar ranges, heading to the goal and
distance to it, with the history the task was trained with: tb3rl.history) to Q-values [B, 5], the greedy
action [B] and a validity flag [B]; an actor-critic's (env.actions=continuous) to its deterministic angular
command [B, 1] and the flag. ``policy.json`` beside it says how to build the observation and what each
output does (it is the task's contract, so a robot driver need not read this code). Dropout is off: the
policy a test protocol runs with epsilon 0.

A row with a non-finite observation or output is invalid: its flag is false and its action is
``STOP_ACTION`` (-1), or its command 0, which mean "stand still" (a robot must not turn on garbage, and
ONNX cannot raise).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import torch
from torch import nn

from tb3rl import robot
from tb3rl.errors import ConfigError
from tb3rl.files import refuse_links, write_text_atomic

FORMATS = {"torchscript": "policy.pt", "onnx": "policy.onnx"}
# policy.json's layout; 2: the outputs include the validity flag; 3: history; 4: actions.kind (continuous commands);
# 5: twist commands (actions.linear_range_m_s)
POLICY_FORMAT_VERSION = 5
# a version 2 file's observation is one frame; before 4, discrete actions; before 5, no twist commands
READABLE_FORMAT_VERSIONS = (2, 3, 4, 5)
STOP_ACTION = -1  # an invalid row's action: zero linear and angular velocity


class GreedyPolicy(nn.Module):
    """Q-network -> (Q-values, argmax action); a distributional network's Q-values are the means of
    its per-action distributions over ``support`` (what TorchRL's C51 actor takes the argmax of)."""

    def __init__(self, q_network: nn.Module, support: torch.Tensor | None = None) -> None:
        super().__init__()
        self.q_network = q_network
        self.register_buffer("support", support)

    def forward(self, observation: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        q_values = self.q_network(observation)
        if self.support is not None:  # [B, atoms, actions] logits
            q_values = (q_values.softmax(-2) * self.support[:, None]).sum(-2)
        valid = torch.isfinite(observation).all(-1) & torch.isfinite(q_values).all(-1)
        action = torch.where(valid, q_values.argmax(-1), torch.full_like(valid, STOP_ACTION, dtype=torch.long))
        return q_values, action, valid


class CommandPolicy(nn.Module):
    """An actor-critic's deterministic actor -> (command [B, 1] in rad/s, or a twist's [B, 2] in m/s and rad/s;
    validity flag [B])."""

    def __init__(self, actor: nn.Module) -> None:
        super().__init__()
        self.actor = actor

    def forward(self, observation: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        command = self.actor(observation)
        valid = torch.isfinite(observation).all(-1) & torch.isfinite(command).all(-1)
        return torch.where(valid[:, None], command, torch.zeros_like(command)), valid


def _outputs(env_config: Any, algo: Any) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """policy.json's ``outputs``, ``invalid_rows`` and ``actions`` for discrete actions or continuous commands."""
    if env_config.continuous:
        outputs = {"command": [None, len(env_config.command_bounds[0])], "valid": [None]}
        invalid = {"when": "an observation or command that is not finite", "valid": False, "command": 0.0}
        actions = {"kind": env_config.actions, "angular_range_rad_s": list(env_config.angular_range)}
        if env_config.twist:  # the command's columns: [linear, angular]
            actions["linear_range_m_s"] = list(env_config.linear_range)
    else:
        outputs = {"q_values": [None, len(env_config.angular_velocities)], "action": [None], "valid": [None]}
        invalid = {"when": "an observation or Q-value that is not finite", "valid": False, "action": STOP_ACTION}
        actions = {"kind": "discrete", "angular_velocities_rad_s": list(env_config.angular_velocities)}
        if algo.actor_critic.loss:  # a policy's greedy action is the most probable: the largest logit
            actions["q_values_are"] = f"the policy's logits ({algo.name})"
    invalid["meaning"] = "stop: zero linear and angular velocity; the row's other outputs mean nothing"
    return outputs, invalid, actions


def metadata(agent: Any, checkpoint: Path, num_inputs: int) -> dict[str, Any]:
    """What a runtime needs besides the weights: the observation layout, thresholds and actions
    (``agent``: :class:`tb3rl.training.evaluate.LoadedAgent`)."""
    trained, env_config = agent.trained, agent.env_config
    history = env_config.history
    beams = history.num_beams
    outputs, invalid, actions = _outputs(env_config, trained.algo)
    return {
        "format_version": POLICY_FORMAT_VERSION,
        "source_checkpoint": str(checkpoint),
        "source_sha256": hashlib.sha256(checkpoint.read_bytes()).hexdigest(),
        "algo": trained.algo.name,
        "seed": trained.seed,
        "trained_in": agent.world.name,
        "inputs": {"observation": [None, num_inputs]},
        "outputs": outputs,
        "invalid_rows": invalid,
        "history": history.describe(),  # how frames make the observation; the indices below are a frame's
        "observation": {
            "ranges": {"index": [0, beams], "beam_angles_rad": robot.beam_angles(beams), "unit": "m"},
            "heading": {"index": beams, "unit": "rad", "range": [-3.141592653589793, 3.141592653589793]},
            "distance": {"index": beams + 1, "unit": "m", "decimals": env_config.distance_decimals},
            "lidar_range": [env_config.lidar_range_min, env_config.lidar_range_max],
            "beyond_range_value": env_config.lidar_beyond_range_value,
            "below_range_value": env_config.lidar_below_range_value,
        },
        "actions": {
            **actions,
            "linear_velocity_m_s": env_config.linear_velocity,
            "control_dt_s": env_config.control_dt,
        },
        "thresholds": {"goal_radius_m": env_config.goal_radius, "collision_distance_m": env_config.collision_distance},
        "frames": {
            "scan": "base_scan",
            "lidar_mount_offset_m": robot.LIDAR_MOUNT_OFFSET,  # base_scan along the heading from base_footprint
            "pose": "base_footprint in odom (odometry)",
            "goal": "a point in odom",
        },
    }


def greedy_policy(agent: Any) -> tuple[GreedyPolicy | CommandPolicy, int]:
    """A loaded agent's (tb3rl.training.evaluate.LoadedAgent) greedy policy, inference only, and its input size."""
    if agent.env_config.continuous:
        actor = agent.actor.module  # tb3rl.training.actor_critic.make_greedy_actor: MLP, then the squash
        policy = CommandPolicy(actor).eval().requires_grad_(False)
        return policy, next(m for m in actor.modules() if isinstance(m, nn.Linear)).in_features
    q_network = agent.actor.module[0].module
    algo = agent.trained.algo
    support = None
    if algo.loss.distributional:
        support = torch.linspace(algo.support.v_min, algo.support.v_max, algo.support.atoms)
    policy = GreedyPolicy(q_network, support).eval().requires_grad_(False)  # inference only, in any runtime
    return policy, next(m for m in q_network.modules() if isinstance(m, nn.Linear)).in_features


def export_policy(checkpoint: Path, out_dir: Path, format: str) -> dict[str, Path]:
    """Write ``policy.pt`` or ``policy.onnx`` and ``policy.json`` into ``out_dir``; their paths."""
    from tb3rl.training.evaluate import load_actor

    if format not in FORMATS:
        raise ConfigError(f"format: unknown '{format}' (expected one of {sorted(FORMATS)})")
    agent = load_actor(checkpoint, torch.device("cpu"))
    policy, num_inputs = greedy_policy(agent)
    example = torch.zeros(2, num_inputs)
    out_dir.mkdir(parents=True, exist_ok=True)
    refuse_links(out_dir)
    path = out_dir / FORMATS[format]
    tmp = path.with_name(path.name + ".tmp")
    with torch.no_grad():
        if format == "torchscript":
            torch.jit.trace(policy, example).save(str(tmp))
        else:
            _export_onnx(policy, example, tmp, continuous=agent.env_config.continuous)
    tmp.replace(path)  # a whole file or none
    info = out_dir / "policy.json"
    write_text_atomic(info, json.dumps(metadata(agent, checkpoint, num_inputs), indent=1))
    return {"policy": path, "metadata": info}


def _export_onnx(policy: nn.Module, example: torch.Tensor, path: Path, continuous: bool) -> None:
    try:
        import onnxscript  # noqa: F401  (torch's ONNX exporter needs it)
    except ImportError:
        raise ConfigError("format=onnx needs the export extra: pip install 'tb3rl[export]'") from None
    torch.onnx.export(
        policy,
        (example,),
        str(path),
        input_names=["observation"],
        output_names=["command", "valid"] if continuous else ["q_values", "action", "valid"],
        dynamic_shapes={"observation": {0: torch.export.Dim("batch")}},
        dynamo=True,
        external_data=False,
        verbose=False,
    )
