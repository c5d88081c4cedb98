"""A run folder's files, read so that opening a run never runs code from it.

Evaluation, recording, export and the benchmark's report read a run through ``load_policy`` and
``load_statistics``: the policy's weights from SB3's zip as tensors only (``torch.load(weights_only=True)``, into
a model built from the run's YAML config, no entry of the zip's ``data`` unpickled) and the normalisation
statistics from ``.npz`` files (``allow_pickle=False``). Neither pickle nor cloudpickle is used.

Resuming a run needs what SB3 stores only as pickles (the model's whole state, with its optimizer, and an
off-policy algorithm's replay buffer). ``--resume`` loads them only where the run's ``manifest.json``, which this
package writes beside every file it saves, lists each with the SHA-256 it was written with (``verify``); a
folder without one (written before manifests existed, or not by this package) needs ``--trust-pickles``.
"""

from __future__ import annotations

import hashlib
import json
import os
import zipfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

MANIFEST = "manifest.json"
TRUST_PICKLES_HELP = (
    "unpickle what the run folder holds where nothing vouches for it (a folder from before manifests and .npz "
    "statistics): this runs any code the pickles hold, so only for folders you trust"
)


class DamagedFileError(ValueError):
    """A run's file that exists but cannot be read: truncated, overwritten, or not what its name says."""


class UntrustedFileError(DamagedFileError):
    """A pickle that this package cannot vouch for: it is not in the run's manifest, or differs from it."""


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as file:
        for block in iter(lambda: file.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def write_atomically(path: Path, write: Any) -> None:
    """``write(temporary_path)``, then rename it to ``path``: a file of the run is whole or absent, even
    when the disk fills or the process is killed while it is written."""
    temporary = path.with_name(f".tmp-{path.name}")
    try:
        write(temporary)
        os.replace(temporary, path)
    finally:
        temporary.unlink(missing_ok=True)


def record(run_dir: Path, paths: Iterable[Path]) -> None:
    """Add the SHA-256 of each of ``paths`` (files of ``run_dir``, just written) to the run's manifest."""
    run_dir = Path(run_dir)
    manifest = run_dir / MANIFEST
    entries = json.loads(manifest.read_text())["files"] if manifest.exists() else {}
    for path in paths:
        entries[Path(path).resolve().relative_to(run_dir.resolve()).as_posix()] = _sha256(Path(path))
    body = json.dumps({"written_by": "omni3_gym", "files": dict(sorted(entries.items()))}, indent=1)
    write_atomically(manifest, lambda p: Path(p).write_text(body))


def verify(run_dir: Path, paths: Iterable[Path], trust_pickles: bool = False) -> None:
    """An ``UntrustedFileError`` unless each of ``paths`` is in the run's manifest with the hash it has now;
    ``trust_pickles`` skips the check (a run folder from before manifests, trusted by its user)."""
    if trust_pickles:
        return
    run_dir = Path(run_dir)
    manifest = run_dir / MANIFEST
    if not manifest.exists():
        raise UntrustedFileError(
            f"{run_dir}: no {MANIFEST}, so nothing says this package wrote its pickles (a run folder from before "
            "manifests, or from elsewhere), and loading a pickle runs whatever code it holds; pass --trust-pickles "
            "to load them if you trust where the folder came from"
        )
    try:
        entries = json.loads(manifest.read_text())["files"]
    except (ValueError, KeyError, TypeError, UnicodeDecodeError) as error:
        raise UntrustedFileError(f"{manifest}: not a manifest this package wrote ({error})") from None
    for path in paths:
        name = Path(path).resolve().relative_to(run_dir.resolve()).as_posix()
        if name not in entries:
            raise UntrustedFileError(
                f"{path}: not in the run's {MANIFEST}, so this package did not write it; refusing to unpickle it "
                "(delete it, or pass --trust-pickles if you trust it)"
            )
        if _sha256(Path(path)) != entries[name]:
            raise UntrustedFileError(
                f"{path}: differs from what this package wrote (its SHA-256 is not the manifest's): damaged or "
                "changed since, so it is not unpickled; delete the checkpoint to resume from the one before, or "
                "pass --trust-pickles if you trust it"
            )


# --- normalisation statistics ------------------------------------------------------------------------------------


class Normalization:
    """A VecNormalize's statistics, read from ``.npz``: ``normalize_obs`` is VecNormalize's, to the bit.

    Attributes as VecNormalize names them: ``norm_obs``, ``norm_reward``, ``norm_obs_keys`` (dict observations),
    ``obs_rms`` (an object with ``mean``, ``var``, ``count``, or a dict of them by key), ``ret_rms``, ``clip_obs``,
    ``clip_reward``, ``epsilon``, ``gamma``.
    """

    def __init__(self, values: Mapping[str, Any]) -> None:
        self.norm_obs = bool(values["norm_obs"])
        self.norm_reward = bool(values["norm_reward"])
        self.clip_obs = float(values["clip_obs"])
        self.clip_reward = float(values["clip_reward"])
        self.epsilon = float(values["epsilon"])
        self.gamma = float(values["gamma"])
        keys = [str(k) for k in values["norm_obs_keys"]]
        self.norm_obs_keys: list[str] | None = keys or None
        if self.norm_obs_keys is None:
            self.obs_rms: Any = _Moments(values, "obs")
        else:
            self.obs_rms = {key: _Moments(values, f"obs/{key}") for key in self.norm_obs_keys}
        self.ret_rms = _Moments(values, "ret")

    def _normalize(self, obs: np.ndarray, rms: _Moments) -> np.ndarray:
        return np.clip((obs - rms.mean) / np.sqrt(rms.var + self.epsilon), -self.clip_obs, self.clip_obs)

    def normalize_obs(self, obs: Any) -> Any:
        """Observations normalised as VecNormalize (in evaluation mode) normalises them; statistics unchanged."""
        if not self.norm_obs:
            return obs
        if isinstance(obs, dict) and isinstance(self.obs_rms, dict):
            out = dict(obs)
            for key in self.obs_rms:
                out[key] = self._normalize(obs[key], self.obs_rms[key]).astype(np.float32)
            return out
        return self._normalize(obs, self.obs_rms).astype(np.float32)

    def apply_to(self, vec_normalize: Any) -> Any:
        """Put these statistics into an SB3 ``VecNormalize`` (the resumed run's); returns it."""

        def restore(target: Any, moments: _Moments) -> None:
            target.mean, target.var, target.count = moments.mean.copy(), moments.var.copy(), moments.count

        if isinstance(self.obs_rms, dict):
            for key, moments in self.obs_rms.items():
                restore(vec_normalize.obs_rms[key], moments)
        else:
            restore(vec_normalize.obs_rms, self.obs_rms)
        restore(vec_normalize.ret_rms, self.ret_rms)
        return vec_normalize


class _Moments:
    """A RunningMeanStd's mean, var (float64 arrays) and count, under ``prefix`` in an ``.npz``'s arrays."""

    def __init__(self, values: Mapping[str, Any], prefix: str) -> None:
        self.mean = np.asarray(values[f"{prefix}/mean"], dtype=np.float64)
        self.var = np.asarray(values[f"{prefix}/var"], dtype=np.float64)
        self.count = float(values[f"{prefix}/count"])


def save_statistics(vec_normalize: Any, path: Path) -> None:
    """Write a VecNormalize's statistics to ``path`` (``.npz``), whole or not at all."""
    arrays: dict[str, Any] = {
        "norm_obs": vec_normalize.norm_obs, "norm_reward": vec_normalize.norm_reward,
        "clip_obs": vec_normalize.clip_obs, "clip_reward": vec_normalize.clip_reward,
        "epsilon": vec_normalize.epsilon, "gamma": vec_normalize.gamma,
    }  # fmt: skip
    rms = vec_normalize.obs_rms
    keys = list(rms) if isinstance(rms, dict) else []
    arrays["norm_obs_keys"] = np.array(keys, dtype=np.str_)
    for prefix, moments in ([(f"obs/{k}", rms[k]) for k in keys] or [("obs", rms)]) + [("ret", vec_normalize.ret_rms)]:
        arrays[f"{prefix}/mean"], arrays[f"{prefix}/var"] = moments.mean, moments.var
        arrays[f"{prefix}/count"] = moments.count

    def write(temporary: Path) -> None:
        with open(temporary, "wb") as file:
            np.savez(file, **arrays)

    write_atomically(path, write)


def load_statistics(path: Path, observation_space: Any) -> Normalization:
    """The statistics in ``path`` (``.npz``), checked against ``observation_space``; a ``DamagedFileError`` that
    names the file and what is wrong where they are not VecNormalize statistics of that space."""
    from gymnasium import spaces

    try:
        with np.load(path, allow_pickle=False) as data:
            values = {name: data[name] for name in data.files}
        normalization = Normalization(values)
    except (OSError, ValueError, KeyError, TypeError, EOFError, zipfile.BadZipFile) as error:
        raise DamagedFileError(
            f"{path}: not normalisation statistics this package wrote ({type(error).__name__}: {error}); the file "
            "is damaged: use another checkpoint, or delete it"
        ) from None
    if isinstance(observation_space, spaces.Dict):
        wanted = {key: space.shape for key, space in observation_space.spaces.items()}
        given = {k: m.mean.shape for k, m in normalization.obs_rms.items()} if normalization.norm_obs_keys else None
        if given is None or any(wanted.get(key) != shape for key, shape in given.items()):
            raise DamagedFileError(f"{path}: statistics of {given}, but the run's observations are {wanted}")
        moments = list(normalization.obs_rms.values())
    else:
        shape = observation_space.shape
        if normalization.norm_obs_keys is not None or normalization.obs_rms.mean.shape != shape:
            raise DamagedFileError(
                f"{path}: statistics of shape {getattr(normalization.obs_rms, 'mean', np.zeros(0)).shape}, but the "
                f"run's observations are {shape}"
            )
        moments = [normalization.obs_rms]
    for m in [*moments, normalization.ret_rms]:
        if m.var.shape != m.mean.shape or not (np.isfinite(m.mean).all() and (m.var >= 0).all()):
            raise DamagedFileError(f"{path}: statistics with non-finite means or negative variances")
    return normalization


# --- the policy --------------------------------------------------------------------------------------------------


def serialized_entries(path: Path) -> list[str]:
    """The entries of an SB3 zip's ``data`` that SB3 would unpickle (``:serialized:``), read as JSON only."""
    with zipfile.ZipFile(path) as archive:
        data = json.loads(archive.read("data"))
    return sorted(key for key, value in data.items() if isinstance(value, dict) and ":serialized:" in value)


def load_policy(path: Path, config: Mapping[str, Any], env: Any) -> Any:
    """The SB3 model of ``config`` (its algorithm, policy and keyword arguments) on ``env``, with the weights of
    the zip at ``path``: read as tensors only, the zip's ``data`` not unpickled. For prediction and export (an
    off-policy model's replay buffer is kept small; the optimizer's state is not read)."""
    from omni3_gym.experiment import config as config_module

    algo_class = config_module.algorithm_class(config["algo"])
    kwargs = config_module.sb3_kwargs(dict(config), n_actions=int(env.action_space.shape[0]))
    if "buffer_size" in kwargs or config["algo"] in config_module.OFF_POLICY:
        kwargs["buffer_size"] = min(int(kwargs.get("buffer_size", 1000)), 1000)  # the weights are all it needs
    model = algo_class(config["policy"], env, device="cpu", **kwargs)
    model.set_parameters(str(path), exact_match=True, device="cpu")
    return model
