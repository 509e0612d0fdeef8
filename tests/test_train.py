"""Config presets and overrides, exact resumption, and the pipeline end to end."""

import dataclasses

import jax
import numpy as np
import pytest
from toy_envs import ChainGoalEnv

from gcrl_ltl.training import checkpoint as ck
from gcrl_ltl.training import config as C
from gcrl_ltl.training.train import PlainProgress, run_ppo, train_goal_conditioned
from gcrl_ltl.training.validation import ConfigError


def test_preset_and_overrides():
    cfg = C.get_preset("letters")
    assert cfg.ppo.gamma == 0.94 and cfg.ppo.lr == 1e-3 and cfg.ppo.minibatch_size == 256
    new = C.apply_overrides(cfg, ["ppo.lr=3e-4", "ppo.total_steps=2e6", "ppo.policy_hidden=64,32",
                                  "ppo.normalize_advantages=false", "env.config.wrap=false",
                                  "goal_value.rounds=3"])
    assert new.ppo.lr == 3e-4 and new.ppo.total_steps == 2_000_000
    assert new.ppo.policy_hidden == (64, 32) and new.ppo.normalize_advantages is False
    assert new.env.config == {**cfg.env.config, "wrap": False} and new.goal_value.rounds == 3
    assert cfg.ppo.lr == 1e-3  # frozen, untouched
    assert C.replace(cfg, **{"ppo.lr": 5e-4}).ppo.lr == 5e-4
    with pytest.raises(KeyError, match="no field"):
        C.apply_overrides(cfg, ["ppo.learning_rate=1"])
    with pytest.raises(ValueError):
        C.apply_overrides(cfg, ["ppo.num_envs=1.5"])
    with pytest.raises(ValueError, match="unknown preset"):
        C.get_preset("nope")
    d = C.to_dict(new)
    assert d["ppo"]["policy_hidden"] == [64, 32] and d["env"]["config"]["wrap"] is False


def _small_cfg():
    return dataclasses.replace(
        C.TrainConfig(), checkpoint_every=2,
        ppo=C.PPOConfig(num_envs=8, rollout_len=8, total_steps=8 * 8 * 6, epochs=2, minibatches=2,
                        lr=3e-3, gamma=0.9, policy_hidden=(16,), value_hidden=(16,),
                        q_hidden=(16,)))


def test_resume_equals_uninterrupted_run(tmp_path):
    env, cfg = ChainGoalEnv(), _small_cfg()
    trainer, full, full_log = run_ppo(env, cfg, tmp_path / "a.train", progress=False)
    _, part, _ = run_ppo(env, cfg, tmp_path / "b.train", progress=False, stop_after=3,
                         trainer=trainer)
    assert int(part.update) == 3
    assert (tmp_path / "b.train.npz").exists() and (tmp_path / "b.train.json").exists()
    _, resumed, log = run_ppo(env, cfg, tmp_path / "b.train", resume=True, progress=False,
                              trainer=trainer)
    assert log["started_at_update"] == 3
    assert int(resumed.update) == cfg.ppo.num_updates == log["updates"] == full_log["updates"]
    for a, b in zip(jax.tree.leaves(full.params), jax.tree.leaves(resumed.params), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(full.env_state.obs, resumed.env_state.obs)
    # a training state saved under another configuration is refused
    other = C.replace(cfg, **{"ppo.lr": 1e-4})
    with pytest.raises(ck.CheckpointMismatchError, match="ppo.lr was 0.003, now 0.0001"):
        run_ppo(env, other, tmp_path / "b.train", resume=True, progress=False)


def test_pipeline_end_to_end_on_letters(tmp_path):
    overrides = ["ppo.num_envs=8", "ppo.rollout_len=8", "ppo.total_steps=128",
                 "ppo.minibatches=2", "ppo.epochs=1", "ppo.policy_hidden=16",
                 "ppo.value_hidden=16", "ppo.q_hidden=16", "goal_value.hidden=16",
                 "goal_value.rounds=1", "goal_value.num_envs=8", "goal_value.length=75",
                 "goal_value.samples_per_round=256", "goal_value.epochs=1",
                 "goal_value.minibatch_size=128", "eval.num_envs=16",
                 "next_labels.num_envs=8", "next_labels.length=10", "next_labels.updates=5",
                 "next_labels.minibatch_size=16", "next_labels.hidden=16"]
    path = train_goal_conditioned("letters", overrides=overrides, out_dir=tmp_path,
                                  progress=False)
    ckpt = ck.load_checkpoint(path)
    assert set(ckpt.params) == {"policy", "value", "q", "goal_value", "next_labels"}
    meta = ckpt.metadata
    assert meta["networks"]["next_labels"] == [637, 16, 48]
    assert meta["training"]["next_labels"]["check"]["pairs"] == 8 * 10 * 4
    assert meta["env_name"] == "letters" and meta["base_observation_size"] == 637
    assert meta["goal_size"] == 49 and meta["action_size"] == 4 and len(meta["propositions"]) == 12
    assert meta["training"]["env_steps"] == 128
    assert set(meta["evaluation"]) >= {"policy_mode", "q_argmax", "policy_sample", "goal_value"}
    assert ckpt.goal_vectors.shape == (12, 49)
    assert (tmp_path / "letters.train.npz").exists()
    # the agent loads 𝒱 with the input and head it was trained with (the preset's)
    from gcrl_ltl.goal_values.values import GoalValueSpec
    assert GoalValueSpec.from_dict(meta["goal_value_input"]) == C.get_preset(
        "letters").goal_value.spec
    assert meta["goal_value_input"]["input"] == "letters_centred"


def test_a_diverging_run_stops_at_the_first_nan_and_keeps_the_last_good_state(tmp_path):
    from gcrl_ltl.training.train import TrainingDivergedError

    env = ChainGoalEnv()
    bad = C.replace(_small_cfg(), **{"ppo.lr": float("inf")})
    with pytest.raises(TrainingDivergedError, match="update 1: .* is not finite"):
        run_ppo(env, bad, tmp_path / "run.train", progress=False)
    assert ck.read_metadata(tmp_path / "run.train")["updates"] == 0
    _, kept, _ = run_ppo(env, bad, tmp_path / "run.train", resume=True, progress=False,
                         stop_after=0)
    assert int(kept.update) == 0
    assert all(np.isfinite(np.asarray(x)).all() for x in jax.tree.leaves(kept.params))


def test_resume_may_extend_the_run_but_names_fields_that_change_the_result(tmp_path):
    env, cfg = ChainGoalEnv(), _small_cfg()
    run_ppo(env, cfg, tmp_path / "run.train", progress=False)
    longer = C.replace(cfg, **{"ppo.total_steps": cfg.ppo.total_steps * 2,
                               "checkpoint_every": 5})
    _, ts, log = run_ppo(env, longer, tmp_path / "run.train", resume=True, progress=False)
    assert log["started_at_update"] == cfg.ppo.num_updates
    assert int(ts.update) == longer.ppo.num_updates
    with pytest.raises(ck.CheckpointMismatchError, match="ppo.lr was 0.003, now 0.001"):
        run_ppo(env, C.replace(cfg, **{"ppo.lr": 1e-3}), tmp_path / "run.train", resume=True,
                progress=False)


@pytest.mark.parametrize("override, message", [
    ("ppo.num_envs=0", "ppo.num_envs = 0: must be > 0"),
    ("ppo.gamma=2", r"ppo.gamma = 2.0: must be in \(0, 1\]"),
    ("gcsl.action_persistence=1.5", r"gcsl.action_persistence = 1.5: must be in \[0, 1\]"),
    ("ppo.lr=nan", "ppo.lr = nan: must be a finite number"),
    ("checkpoint_every=0", "checkpoint_every = 0: must be > 0"),
    ("env.config.nope=1", "env.config.nope: letters has no such setting"),
    ("env.train_config.nope=1", "env.train_config.nope: letters has no such setting"),
    ("env.name=zones", "chosen by the ENV argument"),
    ("gcsl.achieved_goals=0.5", "needs env.goal_space=achieved"),
    ("gcsl.achieved_values=1", "gcsl.achieved_values = 1.0: needs env.goal_space=achieved"),
    ("gcsl.achieved_values=-1", "gcsl.achieved_values = -1.0: must be >= 0"),
    ("algorithm=gcsl gcsl.horizon=75 gcsl.value_goals=99",
     r"value_goals = 99: must be in \[0, 12\]"),
    ("env.goal_space=achieved", "letters has no achieved-goal space"),
    ("env.goal_space=states", "env.goal_space = 'states': must be one of"),
    ("next_labels.per_proposition=true", "letters declares no proposition_sensors"),
    ("goal_value.loss=bce goal_value.head=linear", "loss='bce' needs head='sigmoid'"),
    ("goal_value.reach_within=-1", "goal_value.reach_within = -1: must be >= 0"),
    ("goal_value.query=any goal_value.target=return", "target='return' needs query='leg'"),
    ("env.value_config.nope=1", "env.value_config.nope: letters has no such setting"),
    ("env.value_config.grid_size=-2", "env.value_config: "),
    ("algorithm=gcsl gcsl.goal_value_fit=both", "gcsl.goal_value_fit = 'both': must be one of"),
    ("algorithm=gcsl gcsl.horizon=75 gcsl.goal_value_fit=legs "
     "goal_value.init_from_critic=false goal_value.loss=bce goal_value.head=linear",
     "loss='bce' needs head='sigmoid'"),
    ("goal_value.hidden=12", r"goal_value.hidden = \(12,\) must be the critic's "
     r"ppo.value_hidden = \(128, 128\)"),
    ("env.primitives=no_such_skills",
     "env.primitives = 'no_such_skills': no checkpoint .*"
     "'gcrl-ltl train letters --skills --out .*'"),
])
def test_bad_settings_are_refused_before_training(tmp_path, override, message):
    from gcrl_ltl.training.validation import ConfigError

    with pytest.raises(ConfigError, match=message):
        train_goal_conditioned("letters", overrides=override.split(), out_dir=tmp_path,
                               progress=False)


def test_progress_fn_sees_every_update_and_logdir_gets_tensorboard_scalars(tmp_path):
    seen = []
    overrides = ["ppo.num_envs=8", "ppo.rollout_len=8", "ppo.total_steps=192",
                 "ppo.minibatches=2", "ppo.epochs=1", "ppo.policy_hidden=16",
                 "ppo.value_hidden=16", "ppo.q_hidden=16", "goal_value.hidden=16",
                 "goal_value.rounds=1", "goal_value.num_envs=8", "goal_value.length=75",
                 "goal_value.samples_per_round=256", "goal_value.epochs=1",
                 "goal_value.minibatch_size=128", "eval.num_envs=16"]
    train_goal_conditioned("letters", overrides=overrides, out_dir=tmp_path, progress=False,
                           progress_fn=lambda step, m: seen.append((step, m)),
                           logdir=tmp_path / "tb")
    assert [s for s, _ in seen] == [64, 128, 192]
    assert {"success_rate", "loss/total", "loss/entropy", "sps"} <= set(seen[0][1])
    assert any(p.name.startswith("events.out.tfevents") for p in (tmp_path / "tb").iterdir())


def test_plain_progress_prints_a_line_at_most_every_interval_and_at_the_end(capsys):
    quiet = PlainProgress(total=3, every_s=3600.0)
    for k in range(3):
        quiet.update(1)
        quiet.set_postfix(sps=f"{100 * k}")
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 1 and lines[0].startswith("3/3 upd (100 %)") and "sps 200" in lines[0]
    chatty = PlainProgress(total=4, initial=1, every_s=0.0)
    for _ in range(3):
        chatty.update(1)
        chatty.set_postfix(loss="0.5")
    assert [ln.split(" (")[0] for ln in capsys.readouterr().out.splitlines()] == [
        "2/4 upd", "3/4 upd", "4/4 upd"]


def test_gcsl_pipeline_end_to_end_on_letters(tmp_path):
    overrides = ["algorithm=gcsl", "gcsl.num_envs=8", "gcsl.horizon=32", "gcsl.total_steps=512",
                 "gcsl.buffer_size=2048", "gcsl.minibatch_size=64",
                 "gcsl.goal_value_minibatch_size=32", "gcsl.policy_hidden=16",
                 "gcsl.value_hidden=16", "gcsl.q_hidden=16", "gcsl.goal_value_hidden=16",
                 "goal_value.length=32", "eval.num_envs=16", "checkpoint_every=1"]
    path = train_goal_conditioned("letters", overrides=overrides, out_dir=tmp_path,
                                  progress=False)
    ckpt = ck.load_checkpoint(path)
    assert set(ckpt.params) == {"policy", "value", "q", "goal_value"}
    meta = ckpt.metadata
    assert meta["training"]["algorithm"] == "gcsl" and meta["training"]["env_steps"] == 512
    assert meta["versions"]["git_commit"] == "unknown" or len(meta["versions"]["git_commit"]) == 40
    from gcrl_ltl.acting.agent import LTLAgent

    result = LTLAgent.load(str(path)).run("F a", episodes=4, seed=0)
    assert result.success.shape == (4,)
    assert meta["goal_value_input"]["input"] == "concat"  # Alg. 2's 𝒱
    assert "goal_value_wall_time_s" not in meta["training"]


def test_a_gcsl_agent_may_ship_the_goal_value_of_the_legs_it_drives(tmp_path):
    """``gcsl.goal_value_fit=legs``: after GCSL, 𝒱 is the ``goal_value`` section's
    regression on the trained agent's own legs (as PPO's), recorded as such, and the
    planner loads it."""
    overrides = ["algorithm=gcsl", "gcsl.num_envs=8", "gcsl.horizon=32", "gcsl.total_steps=512",
                 "gcsl.buffer_size=2048", "gcsl.minibatch_size=64",
                 "gcsl.goal_value_minibatch_size=32", "gcsl.policy_hidden=16",
                 "gcsl.value_hidden=16", "gcsl.q_hidden=16", "gcsl.goal_value_hidden=20",
                 "gcsl.goal_value_fit=legs", "goal_value.length=32", "goal_value.rounds=2",
                 "goal_value.num_envs=8", "goal_value.samples_per_round=256",
                 "goal_value.minibatch_size=64", "goal_value.hidden=16",
                 "goal_value.query=leg", "goal_value.target=return",
                 "goal_value.rule=policy_mode", "env.value_config.pool_seed=5",
                 "eval.num_envs=16"]
    path = train_goal_conditioned("letters", overrides=overrides, out_dir=tmp_path,
                                  progress=False)
    ckpt = ck.load_checkpoint(path)
    meta = ckpt.metadata
    cfg = C.apply_overrides(C.get_preset("letters"), overrides)
    assert meta["goal_value_input"] == cfg.goal_value.spec.to_dict()
    assert meta["networks"]["goal_value"][1:-1] == [16]  # the section's 𝒱, not Alg. 2's
    assert len(meta["training"]["goal_value_losses"]) == 2
    assert "legs" in meta["training"]["how"]
    from gcrl_ltl.goal_values.refit import fit_env_overrides

    # a refit fits on the episodes training fitted 𝒱 on, unless told otherwise
    assert fit_env_overrides(str(path)) == {"pool_seed": 5}
    assert fit_env_overrides(str(path), {"pool_seed": 7, "copies": 1}) == {"pool_seed": 7,
                                                                            "copies": 1}
    from gcrl_ltl.goal_values import refit

    # a refit records the episodes it fitted on as the checkpoint's env.value_config
    gv_cfg = dataclasses.replace(cfg.goal_value, rounds=1)
    _, refit_meta = refit.refit(str(path), gv_cfg, progress=False, eval_episodes=8,
                                env_overrides={"pool_seed": 7})
    assert refit_meta["config"]["env"]["value_config"] == {"pool_seed": 7}
    assert refit_meta["training"]["goal_value_refit"]["env_overrides"] == {"pool_seed": 7}
    assert refit_meta["config"]["env"]["goal_props"] == meta["config"]["env"]["goal_props"]
    from gcrl_ltl.acting.agent import LTLAgent

    result = LTLAgent.load(str(path)).run("F a", episodes=4, seed=0)
    assert result.success.shape == (4,)


def test_train_config_changes_the_training_episodes_only():
    """``env.train_config`` is added to ``env.config`` for the episodes the learner
    collects; the env the agent acts in (sanity evaluation, the checkpoint's
    ``env_config``) is the one of ``env.config`` alone."""
    from gcrl_ltl.training.train import build_env

    cfg = C.apply_overrides(C.get_preset("letters"), ["env.config.copies=1",
                                                      "env.train_config.pool_seed=3"])
    learner, acting = build_env(cfg.env, training=True).env, build_env(cfg.env).env
    assert (learner.config.pool_seed, learner.config.copies) == (3, 1)
    assert (acting.config.pool_seed, acting.config.copies) == (0, 1)
    assert C.to_dict(cfg)["env"]["train_config"] == {"pool_seed": 3}
    shown = {s.key: s.value for s in C.settings(cfg)}
    assert shown["env.train_config.pool_seed"] == 3 and shown["env.config.pool_seed"] == 0
    assert shown["env.train_config.copies"] == 1  # training's copies: env.config's


def test_value_config_changes_the_goal_value_episodes_only():
    """``env.value_config`` is added to ``env.config`` for 𝒱's data alone."""
    from gcrl_ltl.training.train import acting_resample_env, build_env

    cfg = C.apply_overrides(C.get_preset("letters"), ["env.value_config.pool_seed=5",
                                                      "env.train_config.pool_seed=3"])
    assert acting_resample_env(cfg, values=True).env.config.pool_seed == 5
    assert acting_resample_env(cfg).env.config.pool_seed == 0
    assert build_env(cfg.env, training=True).env.config.pool_seed == 3
    assert {s.key: s.value for s in C.settings(cfg)}["env.value_config.pool_seed"] == 5


def test_pairs_parse_from_the_command_line():
    like = ((0, 0),)
    assert C.parse_value("(0,1),(3, 3)", like) == ((0, 1), (3, 3))
    assert C.parse_value("[[2, 2]]", like) == ((2, 2),)
    assert C.parse_value("(0, 0)", like) == ((0, 0),)  # one pair, as `gcrl-ltl config` prints
    with pytest.raises(ValueError, match="tuple of tuples"):
        C.parse_value("(0,1", like)


def test_none_unsets_a_setting_that_may_be_none():
    cfg = C.get_preset("ant16rooms_cpu", "ant16rooms")
    assert cfg.env.goal_dim == 24
    cfg = C.apply_overrides(cfg, ["env.goal_dim=none", "env.goal_space=achieved",
                                  "gcsl.achieved_goals=1"])
    assert (cfg.env.goal_dim, cfg.env.goal_space, cfg.gcsl.achieved_goals) == (
        None, "achieved", 1.0)
    C.validate(cfg)
    with pytest.raises(ConfigError, match="leave env.goal_dim unset"):
        C.validate(C.apply_overrides(cfg, ["env.goal_dim=2"]))
    with pytest.raises(ValueError, match="expected an integer, got 'none'"):
        C.apply_overrides(cfg, ["gcsl.seed=none"])  # an int that may not be None


def test_a_time_box_finishes_and_saves_the_agent_trained_so_far(tmp_path):
    """`max_seconds` ends training after the update that passes it; the agent is still
    finished (𝒱, evaluation) and saved, and the sidecar says where training stopped."""
    overrides = ["algorithm=gcsl", "gcsl.num_envs=8", "gcsl.horizon=32", "gcsl.total_steps=512",
                 "gcsl.buffer_size=2048", "gcsl.minibatch_size=64",
                 "gcsl.goal_value_minibatch_size=32", "gcsl.policy_hidden=16",
                 "gcsl.value_hidden=16", "gcsl.q_hidden=16", "gcsl.goal_value_hidden=16",
                 "goal_value.length=32", "eval.num_envs=16"]
    path = train_goal_conditioned("letters", overrides=overrides, out_dir=tmp_path,
                                  progress=False, max_seconds=1e-9)
    assert path.suffix == ".npz"
    training = ck.read_metadata(path)["training"]
    assert training["updates"] == 1 and training["env_steps"] == 256
    assert training["stopped"] == "time limit of 1e-09 s: stopped after update 1 of 2"
    assert training["command"].endswith("--max-seconds 1e-09")
    assert ck.read_metadata(tmp_path / "letters.train")["updates"] == 1  # resumable


def test_resuming_allows_the_sections_fitted_after_training():
    """𝒱 and the label model are fitted after the updates: their settings may change on
    resume, and a state saved before the label model existed (no next_labels keys)
    resumes; any other change is refused."""
    from gcrl_ltl.training.train import check_resumable

    now = C.to_dict(C.get_preset("letters"))
    saved = {k: v for k, v in now.items() if k != "next_labels"}
    check_resumable(saved, now, "old.train")
    changed = C.to_dict(C.replace(C.get_preset("letters"), **{"next_labels.updates": 5,
                                                               "goal_value.rounds": 2}))
    check_resumable(now, changed, "run.train")
    with pytest.raises(ck.CheckpointMismatchError, match="ppo.gamma"):
        check_resumable(now, C.to_dict(C.replace(C.get_preset("letters"),
                                                 **{"ppo.gamma": 0.9})), "run.train")


def test_pipeline_end_to_end_on_zones_over_the_primitives(tmp_path):
    """The ZoneEnv pipeline (discrete primitive skills over a continuous env): the label
    model is fitted on the env the agent acts in (the primitives), one network for every
    colour, with several horizons, and the loaded agent uses it."""
    from gcrl_ltl.acting.agent import LTLAgent

    overrides = ["ppo.num_envs=8", "ppo.rollout_len=8", "ppo.total_steps=128",
                 "ppo.minibatches=2", "ppo.epochs=1", "ppo.policy_hidden=16",
                 "ppo.value_hidden=16", "ppo.q_hidden=16", "goal_value.hidden=16",
                 "goal_value.rounds=1", "goal_value.num_envs=8", "goal_value.length=40",
                 "goal_value.samples_per_round=128", "goal_value.epochs=1",
                 "goal_value.minibatch_size=64", "eval.num_envs=8", "env.episode_length=40",
                 "next_labels.num_envs=4", "next_labels.length=20", "next_labels.every=10",
                 "next_labels.horizons=1,4", "next_labels.updates=5",
                 "next_labels.minibatch_size=16", "next_labels.hidden=16"]
    path = train_goal_conditioned("zones", preset="zones_cpu", overrides=overrides,
                                  out_dir=tmp_path, progress=False)
    ckpt = ck.load_checkpoint(path)
    assert set(ckpt.params) == {"policy", "value", "q", "goal_value", "next_labels"}
    # per colour: 12 robot sensors + 16 lidar bins in, 4 primitives x 2 horizons out
    assert ckpt.metadata["networks"]["next_labels"] == [28, 16, 8]
    assert ckpt.metadata["training"]["next_labels"]["check"]["pairs"] == 4 * 2 * 4
    agent = LTLAgent.load(str(path))
    assert agent.blocks_exactly and agent.setup.combines
    state = agent._reset(jax.random.split(jax.random.key(0), 2))
    assert agent.entering(state.obs).shape == (2, 4, 4, 2)
