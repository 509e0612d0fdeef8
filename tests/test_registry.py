"""The environment registry: every registered env builds, resets, steps, and is fully declared."""

import importlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import envs_mjx
from gcrl_ltl.evaluation.suites import suite_families
from gcrl_ltl.evaluation.tasks import FAMILIES, sample_tasks
from gcrl_ltl.training import config as C
from planner.planning.conjunctions import planner_for

NAMES = envs_mjx.names()


@pytest.mark.parametrize("name", NAMES)
def test_every_env_builds_resets_steps_and_labels(name):
    spec = envs_mjx.spec(name)
    assert spec.name == name
    env = envs_mjx.make(name)
    state = jax.jit(env.reset)(jax.random.PRNGKey(0))
    assert state.obs.shape == (env.observation_size,)
    action = jnp.zeros((), jnp.int32) if env.discrete_actions else jnp.zeros(env.action_size)
    nxt = jax.jit(env.step)(state, action)
    assert nxt.obs.shape == state.obs.shape and np.isfinite(np.asarray(nxt.obs)).all()
    labels = np.asarray(env.labels(nxt))
    assert labels.shape == (len(env.propositions),) and labels.dtype == bool
    assert np.asarray(spec.position(nxt)).shape == (2,)
    assert isinstance(dict(spec.layout(nxt)), dict)


@pytest.mark.parametrize("name", NAMES)
def test_every_env_declares_presets_suites_and_a_picture(name):
    spec = envs_mjx.spec(name)
    for preset in spec.presets:
        cfg = C.get_preset(preset, name)
        assert cfg.env.name == name
    assert "paper" in spec.suites
    props = envs_mjx.make(name).propositions
    for suite in spec.suites:
        for family in suite_families(name, suite):
            assert FAMILIES[family].env == name and FAMILIES[family].timeout > 0
            formula = sample_tasks(family, 1, props, seed=0)[0]
            planner_for(formula, props, exclusive=spec.agent.exclusive)  # translatable
    module, _, function = spec.draw.partition(":")
    assert callable(getattr(importlib.import_module(module), function))
    assert 0.0 < spec.agent.sigma < 1.0 and spec.agent.action_scores in ("q", "policy")


def test_a_preset_of_another_env_is_refused_by_name():
    with pytest.raises(ValueError, match="is for letters, not zones"):
        C.get_preset("letters", "zones")
    with pytest.raises(ValueError, match="unknown preset 'nope'"):
        C.get_preset("nope")


def test_presets_and_families_are_declared_once():
    assert len(C.presets()) == sum(len(s.presets) for s in envs_mjx.specs())
    declared = [f for s in envs_mjx.specs() for f in s.families]
    assert len(declared) == len(set(declared))


def test_the_ant_acts_at_the_primitive_temperature_it_was_trained_with():
    from gcrl_ltl.acting.agent_envs import agent_env

    assert envs_mjx.spec("ant16rooms").agent.acting_temperature(0.7) == 0.7
    assert envs_mjx.spec("zones").agent.acting_temperature(1.25) == 1.5  # the reference's
    setup = agent_env("ant16rooms", gamma=0.99, timeout=1000, primitives="ant_primitives_cpu",
                      trained_temperature=0.7)
    assert setup.env.temperature == 0.7
