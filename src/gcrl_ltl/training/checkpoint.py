"""Checkpoints: a pytree in ``.npz`` (flat keys such as ``policy/0/w``) + a JSON sidecar.

Layout of ``<name>.npz``:

- parameters under their pytree paths: ``policy/<i>/{w,b}``, ``value/...``,
  ``q/...``, ``goal_value/...`` (and ``log_std`` for Gaussian policies);
- reserved top-level names: ``goal_vectors`` ([P, G], the goal representation the
  networks were trained with), ``opt_state/{count,mu/...,nu/...}``, ``rng``,
  ``step``, and ``__metadata__`` (the JSON metadata as a string, so the ``.npz``
  is self-contained; the ``.json`` sidecar is the same text, for people and tools).

Writes are atomic: each file is written to a temporary file in the same
directory, flushed, fsynced and moved into place with ``os.replace``, so a crash
leaves either the old checkpoint or the new one, never a partial file.

:func:`save_pytree` / :func:`load_pytree` store any pytree (e.g. a whole
``TrainState``, environment state included, for exact resumption) and read it
back into the structure of a template.
"""

from __future__ import annotations

import contextlib
import importlib.resources
import json
import os
import tempfile
import zipfile
import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import jax
import jax.numpy as jnp
import numpy as np

from gcrl_ltl.rl.adam import AdamState

FORMAT_VERSION = 1
RESERVED = ("goal_vectors", "opt_state", "rng", "step", "__metadata__")


def shipped_dir() -> Path:
    """The folder of the committed weights: the package data ``gcrl_ltl.checkpoints`` of an
    installed wheel, or ``checkpoints/`` of a source tree that is only on ``PYTHONPATH``."""
    try:
        return Path(str(importlib.resources.files("gcrl_ltl.checkpoints")))
    except ModuleNotFoundError:
        return Path(__file__).resolve().parents[3] / "checkpoints"


CHECKPOINT_DIR = Path(os.environ.get("GCRL_LTL_CHECKPOINTS") or shipped_dir())
"""Shipped checkpoints (:func:`shipped_dir`; the env var ``GCRL_LTL_CHECKPOINTS`` names
another folder)."""


class CheckpointMismatchError(ValueError):
    """A checkpoint does not fit the environment it is loaded for."""


@dataclass(frozen=True)
class Checkpoint:
    """A loaded checkpoint.

    Attributes:
        params: parameter pytree (dicts of lists of ``{"w", "b"}`` layers).
        metadata: the JSON metadata.
        goal_vectors: ``[P, G]`` or None.
        opt_state: :class:`~gcrl_ltl.rl.adam.AdamState` or None.
        rng: uint32 key data or None.
        step: training step or None.
    """

    params: dict[str, Any]
    metadata: dict[str, Any]
    goal_vectors: np.ndarray | None = None
    opt_state: AdamState | None = None
    rng: np.ndarray | None = None
    step: int | None = None


# ----------------------------------------------------------------------------- paths & I/O


def paths(path: str | os.PathLike) -> tuple[Path, Path]:
    """``(<name>.npz, <name>.json)`` of a checkpoint given as ``<name>``, ``.npz`` or ``.json``."""
    p = Path(path)
    if p.suffix in (".npz", ".json"):
        p = p.with_suffix("")
    return p.with_name(p.name + ".npz"), p.with_name(p.name + ".json")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _atomic_write(path: Path, write: Callable[[IO[bytes]], None]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual permissions
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    try:  # make the rename durable
        dir_fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
    except OSError:
        pass


# ----------------------------------------------------------------------------- flattening


def _key(path) -> str:
    return jax.tree_util.keystr(path, simple=True, separator="/")


def flatten(tree: Any) -> dict[str, np.ndarray]:
    """``{"policy/0/w": array, ...}`` from a pytree (typed PRNG keys stored as key data)."""
    out = {}
    for path, leaf in jax.tree_util.tree_flatten_with_path(tree)[0]:
        if isinstance(leaf, jax.Array) and jax.dtypes.issubdtype(leaf.dtype, jax.dtypes.prng_key):
            leaf = jax.random.key_data(leaf)
        out[_key(path)] = np.asarray(leaf)
    return out


def unflatten(flat: Mapping[str, np.ndarray]) -> dict[str, Any]:
    """Nested dicts from flat keys; a level whose keys are ``0..n-1`` becomes a list."""
    root: dict[str, Any] = {}
    for key, value in flat.items():
        node = root
        *parents, last = key.split("/")
        for part in parents:
            node = node.setdefault(part, {})
        node[last] = value

    def listify(node):
        if not isinstance(node, dict):
            return node
        node = {k: listify(v) for k, v in node.items()}
        if node and all(k.isdigit() for k in node) and sorted(map(int, node)) == list(
                range(len(node))):
            return [node[str(i)] for i in range(len(node))]
        return node

    return listify(root)


def read_metadata(path: str | os.PathLike) -> dict[str, Any]:
    """The metadata of a checkpoint without loading its arrays.

    Raises:
        FileNotFoundError: no such file.
        CorruptCheckpointError: the file is not a readable checkpoint.
    """
    npz_path = paths(path)[0]
    if not npz_path.exists():
        raise FileNotFoundError(f"no checkpoint at {npz_path}")
    with _reading(npz_path):
        with np.load(npz_path, allow_pickle=False) as z:
            return _metadata(z["__metadata__"]) if "__metadata__" in z.files else {}


class CorruptCheckpointError(CheckpointMismatchError):
    """A checkpoint file is truncated, empty or damaged (one-line message naming it)."""


@contextlib.contextmanager
def _reading(npz_path: Path):
    """Turn the many ways a damaged ``.npz`` fails into one :class:`CorruptCheckpointError`."""
    try:
        yield
    except (zipfile.BadZipFile, EOFError, OSError, ValueError, KeyError, zlib.error) as e:
        if isinstance(e, FileNotFoundError | CheckpointMismatchError):
            raise
        reason = (f"{type(e).__name__}: {str(e).splitlines()[0]}" if str(e)
                  else type(e).__name__)
        if npz_path.exists() and not zipfile.is_zipfile(npz_path):
            reason = "not a .npz (zip) archive"
        raise CorruptCheckpointError(
            f"checkpoint {npz_path} is damaged or truncated ({reason}); "
            f"re-save or re-train it") from None


def _metadata(text: Any) -> dict[str, Any]:
    meta = json.loads(str(text))
    if not isinstance(meta, dict):
        raise ValueError("metadata is not a JSON object")
    return meta


def _read_npz(npz_path: Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    if not npz_path.exists():
        raise FileNotFoundError(f"no checkpoint at {npz_path}")
    with _reading(npz_path):
        with np.load(npz_path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        meta = _metadata(arrays.pop("__metadata__")) if "__metadata__" in arrays else {}
    return arrays, meta


# ----------------------------------------------------------------------------- agent checkpoints


def save_checkpoint(
    path: str | os.PathLike,
    params: Mapping[str, Any],
    metadata: Mapping[str, Any],
    *,
    goal_vectors: Any = None,
    opt_state: AdamState | None = None,
    rng: jax.Array | None = None,
    step: int | None = None,
) -> Path:
    """Write ``<path>.npz`` and ``<path>.json`` atomically; returns the ``.npz`` path.

    Args:
        path: destination without extension (a ``.npz``/``.json`` suffix is dropped).
        params: parameter pytree, top-level keys not in :data:`RESERVED`.
        metadata: JSON-serialisable dict (see :func:`env_metadata` for the env fields).
        goal_vectors: ``[P, G]`` goal representation, stored for compatibility checks.
        opt_state, rng, step: optional optimiser state, PRNG key and step counter.
    """
    clash = set(params) & set(RESERVED)
    if clash:
        raise ValueError(f"parameter names {sorted(clash)} are reserved")
    tree: dict[str, Any] = dict(params)
    for name, value in (("goal_vectors", goal_vectors), ("opt_state", opt_state),
                        ("rng", rng), ("step", None if step is None else np.int64(step))):
        if value is not None:
            tree[name] = value
    return save_pytree(path, tree, metadata)


def load_checkpoint(path: str | os.PathLike, env: Any = None) -> Checkpoint:
    """Read a checkpoint written by :func:`save_checkpoint`.

    Args:
        path: ``<name>``, ``<name>.npz`` or ``<name>.json``.
        env: if given, checked with :func:`check_compatible`.

    Raises:
        FileNotFoundError: no such checkpoint.
        CheckpointMismatchError: ``env`` does not fit the checkpoint.
    """
    arrays, meta = _read_npz(paths(path)[0])
    tree = unflatten(arrays)
    goal_vectors = tree.pop("goal_vectors", None)
    opt = tree.pop("opt_state", None)
    rng = tree.pop("rng", None)
    step = tree.pop("step", None)
    ckpt = Checkpoint(
        params=jax.tree.map(jnp.asarray, tree),
        metadata=meta,
        goal_vectors=goal_vectors,
        opt_state=None if opt is None else AdamState(jnp.asarray(opt["count"]),
                                                     jax.tree.map(jnp.asarray, opt["mu"]),
                                                     jax.tree.map(jnp.asarray, opt["nu"])),
        rng=rng,
        step=None if step is None else int(step),
    )
    if env is not None:
        check_compatible(ckpt.metadata, env, ckpt.goal_vectors)
    return ckpt


def layer_widths(layers: Sequence[Mapping[str, Any]]) -> list[int]:
    """An MLP's widths from its layers ``[{"w": [in, out], "b"}, ...]``: input, hidden..., output
    (the checkpoint metadata's ``networks`` entries)."""
    return [int(layer["w"].shape[0]) for layer in layers] + [int(layers[-1]["w"].shape[1])]


def env_metadata(env: Any) -> dict[str, Any]:
    """The fields of an env that a checkpoint must match: sizes and propositions."""
    fields = {"observation_size": int(env.observation_size), "action_size": int(env.action_size)}
    for name in ("base_observation_size", "goal_size"):
        if hasattr(env, name):
            fields[name] = int(getattr(env, name))
    if hasattr(env, "propositions"):
        fields["propositions"] = list(env.propositions)
    return fields


def check_compatible(metadata: Mapping[str, Any], env: Any, goal_vectors: Any = None) -> None:
    """Raise :class:`CheckpointMismatchError` listing every field where ``env`` differs.

    Compares :func:`env_metadata` fields present on both sides and, when both exist,
    the goal vectors (the networks only understand the goals they were trained with).
    """
    problems = []
    for name, value in env_metadata(env).items():
        if name in metadata and metadata[name] != value:
            problems.append(f"{name}: checkpoint has {metadata[name]!r}, env has {value!r}")
    env_goals = getattr(env, "goal_vectors", None)
    if goal_vectors is not None and env_goals is not None:
        a, b = np.asarray(goal_vectors), np.asarray(env_goals)
        if a.shape != b.shape or not np.allclose(a, b, atol=1e-6):
            problems.append("goal_vectors differ (another goal_seed/goal_dim or env version?)")
    if problems:
        name = metadata.get("env_name", "?")
        raise CheckpointMismatchError(
            f"checkpoint trained on env {name!r} does not fit this env:\n  "
            + "\n  ".join(problems))


# ----------------------------------------------------------------------------- any pytree


def save_pytree(path: str | os.PathLike, tree: Any, metadata: Mapping[str, Any]) -> Path:
    """Write any pytree (e.g. a whole ``TrainState``) atomically; returns the ``.npz`` path."""
    text = json.dumps({"format_version": FORMAT_VERSION, **metadata}, indent=2, sort_keys=True,
                      default=str)
    arrays = {**flatten(tree), "__metadata__": np.asarray(text)}
    npz_path, json_path = paths(path)
    _atomic_write(npz_path, lambda f: np.savez(f, **arrays))
    _atomic_write(json_path, lambda f: f.write(text.encode() + b"\n"))
    return npz_path


def load_pytree(path: str | os.PathLike, template: Any) -> tuple[Any, dict[str, Any]]:
    """Read a pytree written by :func:`save_pytree` into the structure of ``template``.

    Raises:
        CheckpointMismatchError: keys or shapes differ from the template.
    """
    arrays, meta = _read_npz(paths(path)[0])
    leaves_with_path, treedef = jax.tree_util.tree_flatten_with_path(template)
    expected = {_key(p) for p, _ in leaves_with_path}
    if expected != set(arrays):
        missing, extra = sorted(expected - set(arrays)), sorted(set(arrays) - expected)
        raise CheckpointMismatchError(
            f"{path}: structure differs from the template (missing {missing[:5]}, "
            f"unexpected {extra[:5]})")
    leaves = []
    for p, like in leaves_with_path:
        value = arrays[_key(p)]
        if isinstance(like, jax.Array) and jax.dtypes.issubdtype(like.dtype, jax.dtypes.prng_key):
            leaves.append(jax.random.wrap_key_data(jnp.asarray(value)))
            continue
        if np.shape(value) != np.shape(like):
            raise CheckpointMismatchError(
                f"{path}: {_key(p)} has shape {np.shape(value)}, expected {np.shape(like)}")
        leaves.append(jnp.asarray(value, dtype=jnp.asarray(like).dtype))
    return jax.tree_util.tree_unflatten(treedef, leaves), meta


PROVENANCE_FIELDS = ("command", "git_commit", "source_state", "config", "env_steps",
                     "wall_time_s", "device", "versions", "created")
"""What every trained checkpoint's sidecar records about how it was made."""


def provenance(metadata: Mapping[str, Any]) -> dict[str, Any]:
    """The :data:`PROVENANCE_FIELDS` of a sidecar, agent or primitives (``None`` where
    absent).

    Agents keep them under ``training`` / ``versions`` / ``config`` (``gcrl_ltl.training.train``),
    primitives under ``command`` / ``log`` / ``ppo`` (``gcrl_ltl.training.primitives``). A sidecar
    written before a field was recorded may say why it is unknown in
    ``provenance_note``.
    """
    training = metadata.get("training") or {}
    log = metadata.get("log") or {}
    versions = metadata.get("versions") or {}
    return {
        "command": training.get("command") or metadata.get("command"),
        "git_commit": versions.get("git_commit"),
        "source_state": versions.get("source_state"),
        "config": metadata.get("config") or metadata.get("ppo"),
        "env_steps": training.get("env_steps", log.get("env_steps")),
        "wall_time_s": training.get("total_wall_time_s", log.get("wall_time_s")),
        "device": training.get("device") or metadata.get("device"),
        "versions": versions or None,
        "created": metadata.get("created"),
    }
