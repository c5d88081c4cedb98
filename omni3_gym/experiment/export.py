"""A trained policy as one file that runs without SB3 or this package: ONNX or TorchScript.

The exported model's one input is the raw observation, float32 of shape (batch, D), as the env
returns it (a goal-conditioned env's dict: its entries concatenated in the observation space's key
order, see ``flat_observation``). The run's VecNormalize statistics are folded in (``(obs - mean) /
sqrt(var + eps)`` clipped to ``clip_obs``), and the output is SB3's deterministic action, float32
(batch, 3) in [-1, 1]: PPO's Gaussian mean clipped to the action space, the squashed (tanh) actor's
output of SAC, TD3 and TQC.
"""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path
from typing import Any

import numpy as np


def observation_keys(space: Any) -> tuple[str, ...] | None:
    """A Dict space's keys, in its order (the exported input's layout); None for a Box."""
    return tuple(space.spaces) if hasattr(space, "spaces") else None


def flat_size(space: Any) -> int:
    """The number of floats of one observation of ``space`` (a Box, or a Dict of them)."""
    if hasattr(space, "spaces"):
        return sum(flat_size(s) for s in space.spaces.values())
    return int(np.prod(space.shape))


def split_observation(flat: Any, space: Any) -> Any:
    """The inverse of ``flat_observation``: ``flat`` (B, D), a numpy array or a torch tensor, itself for a
    Box space, or for a Dict space the dict of its column blocks in the space's key order."""
    if not hasattr(space, "spaces"):
        return flat
    parts, start = {}, 0
    for key, sub in space.spaces.items():
        size = flat_size(sub)
        parts[key] = flat[:, start : start + size]
        start += size
    return parts


def flat_observation(obs: Any, keys: tuple[str, ...] | None = None) -> np.ndarray:
    """An observation as the exported model's input: float32 (batch, D); a dict's entries are
    concatenated in the order of ``keys`` (the observation space's)."""
    if isinstance(obs, dict):
        keys = keys or tuple(obs)
        parts = [np.asarray(obs[key], dtype=np.float32) for key in keys]
        parts = [p.reshape(1, -1) if p.ndim == 1 else p for p in parts]
        return np.concatenate(parts, axis=1)
    array = np.asarray(obs, dtype=np.float32)
    return array.reshape(1, -1) if array.ndim == 1 else array


def deterministic_action(policy: Any, obs: Any) -> Any:
    """SB3's deterministic action of ``policy`` (the mode of its distribution) without building the
    distribution object, whose argument checks ``torch.export`` cannot trace: PPO's Gaussian mean, the
    tanh of SAC's and TQC's Gaussian mean, TD3's actor output. ``sb3_actions`` is the reference."""
    import torch

    actor = getattr(policy, "actor", None)
    if actor is None:  # ActorCriticPolicy: the mean of the action net
        features = policy.extract_features(obs, policy.pi_features_extractor)
        return policy.action_net(policy.mlp_extractor.forward_actor(features))
    if hasattr(actor, "get_action_dist_params"):  # SAC, TQC: the squashed Gaussian's mode
        mean, _, _ = actor.get_action_dist_params(obs)
        return torch.tanh(mean)
    return actor(obs)  # TD3: deterministic, already squashed


def policy_module(model: Any, normalizer: Any | None) -> Any:
    """A ``torch.nn.Module`` from the raw flat observation (B, D) to the deterministic action (B, A)."""
    import torch

    observation_space = model.observation_space
    keys = observation_keys(observation_space)
    low = torch.as_tensor(model.action_space.low, dtype=torch.float32)
    high = torch.as_tensor(model.action_space.high, dtype=torch.float32)
    squashed = bool(model.policy.squash_output)

    def statistics(key: str | None) -> tuple[torch.Tensor, torch.Tensor] | None:
        if normalizer is None or not normalizer.norm_obs:
            return None
        if key is not None and key not in normalizer.norm_obs_keys:
            return None
        rms = normalizer.obs_rms[key] if key is not None else normalizer.obs_rms
        mean = torch.as_tensor(rms.mean, dtype=torch.float32).reshape(-1)
        scale = torch.as_tensor(1.0 / np.sqrt(rms.var + normalizer.epsilon), dtype=torch.float32).reshape(-1)
        return mean, scale

    clip = float(normalizer.clip_obs) if normalizer is not None else 0.0

    class ExportedPolicy(torch.nn.Module):
        low: torch.Tensor  # buffers: they travel with the module into ONNX and TorchScript
        high: torch.Tensor

        def __init__(self) -> None:
            super().__init__()
            self.policy = model.policy
            self.parts = [statistics(k) for k in keys] if keys else [statistics(None)]
            for k, part in enumerate(self.parts):
                if part is not None:
                    self.register_buffer(f"mean_{k}", part[0])
                    self.register_buffer(f"scale_{k}", part[1])
            self.register_buffer("low", low)
            self.register_buffer("high", high)

        def _normalize(self, x: torch.Tensor, k: int) -> torch.Tensor:
            if self.parts[k] is None:
                return x
            mean, scale = getattr(self, f"mean_{k}"), getattr(self, f"scale_{k}")
            return torch.clamp((x - mean) * scale, -clip, clip)

        def forward(self, observation: torch.Tensor) -> torch.Tensor:
            parts = split_observation(observation, observation_space)
            if keys is None:
                obs: Any = self._normalize(parts, 0)
            else:
                obs = {key: self._normalize(parts[key], k) for k, key in enumerate(keys)}
            action = deterministic_action(self.policy, obs)
            if squashed:  # SB3's unscale_action: from [-1, 1] to the space's bounds
                return self.low + 0.5 * (action + 1.0) * (self.high - self.low)
            return torch.maximum(torch.minimum(action, self.high), self.low)

    module = ExportedPolicy()
    module.eval()
    return module


def export_onnx(module: Any, observation_size: int, path: str | Path) -> Path:
    """Write ``module`` as ONNX (torch.export's exporter) with a dynamic batch axis; input ``observation``,
    output ``action``; the weights inside the one file."""
    import torch

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    example = torch.zeros((2, observation_size), dtype=torch.float32)
    with torch.no_grad(), warnings.catch_warnings():
        # torch's exporter uses its own deprecated pytree API internally (torch 2.13); nothing of ours
        warnings.filterwarnings("ignore", message=r".*treespec, LeafSpec", category=FutureWarning)
        torch.onnx.export(
            module,
            (example,),
            str(path),
            input_names=["observation"],
            output_names=["action"],
            dynamic_shapes=({0: torch.export.Dim("batch")},),
            dynamo=True,
            external_data=False,
            verbose=False,  # no progress lines on stdout
        )
    return path


def export_torchscript(module: Any, observation_size: int, path: str | Path) -> Path:
    """Write ``module`` traced as TorchScript (``torch.jit.load(path)(obs)``)."""
    import torch

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    example = torch.zeros((2, observation_size), dtype=torch.float32)
    with torch.no_grad(), warnings.catch_warnings():
        # deprecated in torch, yet what libtorch (C++) loads without Python: asked for beside ONNX
        warnings.simplefilter("ignore", DeprecationWarning)
        traced = torch.jit.trace(module, (example,), check_trace=False)
        traced.save(str(path))
    return path


def sb3_actions(model: Any, normalizer: Any | None, flat: np.ndarray) -> np.ndarray:
    """What SB3 does with the same flat observations: the reference an export is checked against."""
    obs = split_observation(flat, model.observation_space)
    if normalizer is not None:
        obs = normalizer.normalize_obs(obs)
    actions, _ = model.predict(obs, deterministic=True)
    return np.asarray(actions, dtype=np.float64)


def sample_observations(config: dict[str, Any], act: Any, count: int = 1000, seed: int = 20_000) -> np.ndarray:
    """``count`` observations (flat, float32) from the run's env driven by ``act``: 100 episodes at once,
    every step's observations kept, until ``count`` are gathered."""
    from omni3_gym.envs.vector import make_vector_env

    venv = make_vector_env(config["env"]["id"], 100, **config["env"]["kwargs"])
    keys = observation_keys(venv.single_observation_space)
    obs, _ = venv.reset(seed=seed)
    gathered = [flat_observation(obs, keys)]
    while sum(len(g) for g in gathered) < count:
        obs, *_ = venv.step(act(obs))
        gathered.append(flat_observation(obs, keys))
    venv.close()
    return np.concatenate(gathered)[:count]


def _staging(path: Path) -> Path:
    """Where the file ``path`` is written before its check: a hidden sibling, renamed over it once checked."""
    return path.with_name(f".{path.name}.partial")


def export_run(
    run_dir: str | Path,
    out: str | Path,
    which: str = "best",
    torchscript: str | Path | None = None,
    tolerance: float = 1e-5,
    samples: int = 1000,
    trust_pickles: bool = False,
) -> dict[str, Any]:
    """Export a run's policy to ONNX (and TorchScript), check it against SB3 on ``samples`` observations,
    and write ``<out>.json`` beside it (the env, the input layout, the check). A file that fails the
    check is deleted and a ``RuntimeError`` raised, leaving the files already at ``out`` and ``torchscript``
    as they were."""
    import onnxruntime
    import torch

    from omni3_gym.experiment.evaluation import load_run

    trained = load_run(run_dir, which, trust_pickles)
    model, normalizer, config = trained.model, trained.normalizer, trained.config
    module = policy_module(model, normalizer)
    size = flat_size(model.observation_space)
    keys = observation_keys(model.observation_space)
    out = Path(out)
    # written beside their names and renamed once checked: a failed check leaves an earlier export as it was
    staged = {out: _staging(out)}
    try:
        export_onnx(module, size, staged[out])
        session = onnxruntime.InferenceSession(str(staged[out]), providers=["CPUExecutionProvider"])

        def reference_act(obs: Any) -> np.ndarray:
            return sb3_actions(model, normalizer, flat_observation(obs, keys))

        flat = sample_observations(config, reference_act, samples)
        reference = sb3_actions(model, normalizer, flat)
        differences = {
            "onnxruntime": float(np.max(np.abs(session.run(["action"], {"observation": flat})[0] - reference)))
        }
        if torchscript is not None:
            torchscript = Path(torchscript)
            staged[torchscript] = export_torchscript(module, size, _staging(torchscript))
            with torch.no_grad(), warnings.catch_warnings():
                warnings.simplefilter("ignore", DeprecationWarning)  # torch.jit.load: see export_torchscript
                scripted = torch.jit.load(str(staged[torchscript]))(torch.as_tensor(flat)).numpy()
            differences["torchscript"] = float(np.max(np.abs(scripted - reference)))
        worst = max(differences.values())
        if not worst <= tolerance:
            raise RuntimeError(
                f"the export differs from SB3's policy by {worst:.3g} (> {tolerance:g}) on {samples} observations "
                f"({differences}); nothing was written"
            )
        for final, path in staged.items():
            os.replace(path, final)
    finally:  # a failed check, an error or an interrupt: the staged files go
        for path in staged.values():
            path.unlink(missing_ok=True)
    written = list(staged)
    report = {
        "run_dir": str(run_dir),
        "model": str(trained.path),
        "env_id": config["env"]["id"],
        "env_kwargs": config["env"]["kwargs"],
        "algorithm": config["algo"],
        "input": {
            "name": "observation",
            "shape": ["batch", size],
            "dtype": "float32",
            "layout": list(keys) if keys else "the env's observation",
        },
        "output": {"name": "action", "shape": ["batch", 3], "range": [-1.0, 1.0]},
        "vecnormalize_folded_in": normalizer is not None and bool(normalizer.norm_obs),
        "checked_observations": samples,
        "max_abs_difference": differences,
        "files": [str(p) for p in written],
    }
    Path(f"{out}.json").write_text(json.dumps(report, indent=2))
    return report
