"""The policy a drive runs, from a checkpoint (weights only) or an ONNX export, with its contract."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from tb3rl.bridge.core import Contract, Policy
from tb3rl.errors import UserInputError
from tb3rl.files import read_json


def policy_from_checkpoint(checkpoint: Path) -> tuple[Policy, Contract]:
    """A training run's greedy policy (the network of ``checkpoint.pt``, loaded with ``weights_only=True``)."""
    import torch

    from tb3rl.export import greedy_policy, metadata
    from tb3rl.training.evaluate import load_actor

    agent = load_actor(checkpoint, torch.device("cpu"))
    network, num_inputs = greedy_policy(agent)
    contract = Contract.from_metadata(metadata(agent, checkpoint, num_inputs))

    def act(observation: np.ndarray) -> tuple[np.ndarray, float]:
        with torch.no_grad():
            *outputs, valid = network(torch.as_tensor(observation, dtype=torch.float32)[None])
        return _row(contract, [o.numpy() for o in outputs], bool(valid[0]))

    return act, contract


def _row(contract: Contract, outputs: list[np.ndarray], valid: bool) -> tuple[np.ndarray, float]:
    """The policy's outputs for one observation as the driver takes them (tb3rl.bridge.core.Policy)."""
    if contract.angular_range is not None:  # (command [1, 1] or a twist's [1, 2], valid)
        command = outputs[0][0]
        return command, float(command[-1]) if valid else math.nan
    q_values, action = outputs  # STOP_ACTION where the row is invalid
    return q_values[0], int(action[0])


def policy_from_export(folder: Path) -> tuple[Policy, Contract]:
    """An export folder's ``policy.onnx`` and ``policy.json`` (launch/export.py format=onnx). A TorchScript
    archive holds code, and a file we load never runs code: drive its checkpoint instead."""
    from tb3rl.export import READABLE_FORMAT_VERSIONS

    folder = folder if folder.is_dir() else folder.parent
    if not (folder / "policy.onnx").is_file():
        found = " (a TorchScript archive holds code: drive its checkpoint)" if (folder / "policy.pt").exists() else ""
        raise UserInputError(f"export: '{folder}' holds no policy.onnx{found}")
    try:
        meta = read_json(folder / "policy.json")
    except UserInputError as error:  # a link, a fifo, too large, not JSON: the message names only the path
        raise UserInputError(f"export: {error}") from None
    except OSError as error:
        raise UserInputError(f"export: '{folder / 'policy.json'}' cannot be read ({error.strerror})") from None
    try:
        contract = Contract.from_metadata(meta)
    except (ValueError, KeyError, TypeError, AttributeError) as error:
        raise UserInputError(f"export: '{folder / 'policy.json'}' is not a policy's ({type(error).__name__})") from None
    if meta.get("format_version") not in READABLE_FORMAT_VERSIONS:
        raise UserInputError(
            f"export: '{folder / 'policy.json'}' is not of format_version "
            f"{' or '.join(map(str, READABLE_FORMAT_VERSIONS))} "
            "(an older export has no validity flag): export the checkpoint again"
        )
    try:
        import onnxruntime
    except ImportError:
        raise UserInputError("export: an ONNX policy needs onnxruntime (pip install 'tb3rl[export]')") from None
    session = onnxruntime.InferenceSession(str(folder / "policy.onnx"), providers=["CPUExecutionProvider"])
    name = session.get_inputs()[0].name

    def act(observation: np.ndarray) -> tuple[np.ndarray, float]:
        *outputs, valid = session.run(None, {name: observation[None].astype(np.float32)})
        return _row(contract, outputs, bool(valid[0]))

    return act, contract
