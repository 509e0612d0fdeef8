"""JAX's persistent compilation cache for the commands that run agents.

A ``gcrl-ltl eval`` or ``run`` compiles the same rollout, reset and value functions
every time it starts (on a 2-core CPU, 10-17 s of a depth-15 evaluation row). With
the cache on, XLA's compiled executables are kept on disk and a later command with
the same shapes loads them instead of compiling: the same executables, so the same
numbers.

Where: ``$GCRL_LTL_COMPILE_CACHE`` if set (empty, ``0`` or ``off``: no cache), else
``$XDG_CACHE_HOME/gcrl-ltl/jax`` (``~/.cache/gcrl-ltl/jax``). A directory that cannot
be created leaves the cache off; a cache directory already chosen through JAX's own
settings (``JAX_COMPILATION_CACHE_DIR``) is kept.
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

ENV = "GCRL_LTL_COMPILE_CACHE"
#: Most bytes the cache keeps on disk where the ``filelock`` package is installed (JAX
#: then evicts the least recently used entries; without it JAX cannot bound the size:
#: a depth-15 row writes about 3 MB).
MAX_BYTES = 512 * 2**20
_OFF = ("", "0", "off", "false", "no")


def cache_dir(environ: dict[str, str] | None = None) -> Path | None:
    """The directory to use (None: off), from ``environ`` (default ``os.environ``)."""
    env = os.environ if environ is None else environ
    if ENV in env:
        value = env[ENV].strip()
        return None if value.lower() in _OFF else Path(value).expanduser()
    base = env.get("XDG_CACHE_HOME") or str(Path("~/.cache").expanduser())
    return Path(base) / "gcrl-ltl" / "jax"


def enable(environ: dict[str, str] | None = None) -> Path | None:
    """Turn the cache on (see the module docstring); returns the directory in use."""
    chosen = _jax_setting("jax_compilation_cache_dir")
    if chosen:
        return Path(chosen)
    path = cache_dir(environ)
    if path is None:
        return None
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    if not os.access(path, os.W_OK):
        return None
    _set_jax("jax_compilation_cache_dir", str(path))
    _set_jax("jax_persistent_cache_min_compile_time_secs", 0.0)
    if importlib.util.find_spec("filelock") is not None:  # JAX needs it to evict
        _set_jax("jax_compilation_cache_max_size", MAX_BYTES)
    return path


def _jax_setting(name: str):
    import jax

    return getattr(jax.config, name)


def _set_jax(name: str, value) -> None:
    import jax

    jax.config.update(name, value)
