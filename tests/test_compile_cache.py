"""The persistent compilation cache of eval/run: where it goes, how it is turned off."""

from __future__ import annotations

from pathlib import Path

from gcrl_ltl.training import compile_cache


def test_cache_dir_from_the_environment(tmp_path):
    assert compile_cache.cache_dir({"XDG_CACHE_HOME": str(tmp_path)}) == (
        tmp_path / "gcrl-ltl" / "jax")
    assert compile_cache.cache_dir({compile_cache.ENV: str(tmp_path / "c")}) == tmp_path / "c"
    for off in ("", "0", "off", " OFF "):
        assert compile_cache.cache_dir({compile_cache.ENV: off}) is None
    assert compile_cache.cache_dir({}) == Path("~/.cache/gcrl-ltl/jax").expanduser()


def test_enable_sets_jax_up_once_and_skips_unwritable_places(tmp_path, monkeypatch):
    settings = {"jax_compilation_cache_dir": None}
    updates = {}
    monkeypatch.setattr(compile_cache, "_jax_setting", settings.get)
    monkeypatch.setattr(compile_cache, "_set_jax", updates.__setitem__)
    assert compile_cache.enable({compile_cache.ENV: "off"}) is None and not updates
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert compile_cache.enable({compile_cache.ENV: str(blocker / "sub")}) is None
    assert not updates
    got = compile_cache.enable({compile_cache.ENV: str(tmp_path / "cache")})
    assert got == tmp_path / "cache" and got.is_dir()
    assert updates["jax_compilation_cache_dir"] == str(got)
    assert updates["jax_persistent_cache_min_compile_time_secs"] == 0.0
    settings["jax_compilation_cache_dir"] = "/elsewhere"
    assert compile_cache.enable({compile_cache.ENV: str(tmp_path / "other")}) == Path("/elsewhere")
