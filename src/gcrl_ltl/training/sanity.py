"""Sanity numbers of a trained goal-conditioned agent: single-goal reaching, V, Q and 𝒱.

- :func:`evaluate_goal_reaching`: one episode per env from a fresh reset, under three
  action rules: the policy's mode, ``argmax_a Q(s, g, a)`` (what the LTL agent executes)
  and the sampling policy; success rate, steps to the goal, and how well ``V(s_0, g)``
  predicts the sampling policy's discounted return.
- :func:`goal_value_sanity`: on goal-chasing trajectories, 𝒱(s_0, g_from, g_to) against
  the empirical discounted return of going from ``g_from`` (just reached) to the next goal,
  and :func:`goal_value_calibration`.
- :func:`goal_value_calibration`: the agent (acting by its own rule) chases random goal
  sequences; for every leg to ``g_i`` followed by a leg to ``g_j``, 𝒱(s, g_i, g_j) at the
  state ``s`` where the leg to ``g_i`` starts against the measured return of the leg to
  ``g_j``: the calibration the planner relies on.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from gcrl_ltl.goal_values.goal_value_train import (
    collect_goal_value_data,
    find_legs,
    leg_return,
    leg_samples,
    rule_act_fn,
)
from gcrl_ltl.goal_values.values import (
    GoalValueSpec,
    goal_value_places,
    goal_value_query,
    goal_value_table,
    has_places,
    planner_values,
    start_place,
    value_all_goals,
)
from gcrl_ltl.rl.networks import ActorCritic, act, critic
from gcrl_ltl.rl.nn import apply as nn_apply
from gcrl_ltl.rl.rollout import split_done
from gcrl_ltl.training.config import learner

RULES = ("policy_mode", "q_argmax", "policy_sample")


def _corr(a: np.ndarray, b: np.ndarray) -> float:
    if len(a) < 2 or np.std(a) == 0 or np.std(b) == 0:
        return float("nan")
    return float(np.corrcoef(a, b)[0, 1])


def first_episode_outcome(termination, truncation, reward) -> tuple[np.ndarray, np.ndarray]:
    """Success and length of each env's first episode from ``[T, N]`` rollout arrays.

    Returns:
        ``(success bool[N], steps int[N])``; envs whose first episode did not end within
        ``T`` steps count as failures of length ``T``.
    """
    done = np.maximum(termination, truncation) > 0
    ended = done.any(0)
    first = np.where(ended, done.argmax(0), done.shape[0] - 1)
    idx = np.arange(done.shape[1])
    success = ended & (termination[first, idx] > 0) & (reward[first, idx] > 0)
    return success, first + 1


def evaluate_goal_reaching(env: Any, nets: ActorCritic, params: dict[str, Any],
                           cfg: Any) -> dict[str, Any]:
    """Single-goal success under :data:`RULES` (``cfg.eval``: episodes, seed)."""
    n, length = cfg.eval.num_envs, cfg.env.episode_length
    gamma = learner(cfg).gamma

    def choose(rule, rng, obs):
        if rule == "q_argmax":
            return jnp.argmax(nets.q.apply(params["q"], obs), -1).astype(jnp.int32)
        return act(nets, params, rng, obs, greedy=rule == "policy_mode")[0]

    @jax.jit
    def run(rng):
        k_reset, k_run = jax.random.split(rng)
        state = jax.vmap(env.reset)(jax.random.split(k_reset, n))
        v0 = critic(nets, params, state.obs)

        def per_rule(rule):
            def step(s, key):
                nxt = jax.vmap(env.step)(s, choose(rule, key, s.obs))
                term, trunc = split_done(nxt)
                return nxt, (term, trunc, nxt.reward)

            return jax.lax.scan(step, state, jax.random.split(k_run, length))[1]

        return v0, {rule: per_rule(rule) for rule in RULES}

    v0, outs = jax.device_get(run(jax.random.key(cfg.eval.seed)))
    result: dict[str, Any] = {"episodes": n, "episode_length": length, "seed": cfg.eval.seed}
    for rule in RULES:
        success, steps = first_episode_outcome(*outs[rule])
        entry = {"success_rate": round(float(success.mean()), 4),
                 "mean_steps_to_goal": round(float(steps[success].mean()), 3)
                 if success.any() else None,
                 "p95_steps_to_goal": int(np.percentile(steps[success], 95))
                 if success.any() else None}
        if rule == "policy_sample":
            ret = np.where(success, gamma ** (steps - 1.0), 0.0)
            entry["v0_vs_return_corr"] = round(_corr(np.asarray(v0), ret), 4)
            entry["v0_mean"] = round(float(np.mean(v0)), 4)
            entry["return_mean"] = round(float(ret.mean()), 4)
        result[rule] = entry
    return result


def goal_value_sanity(env_resample: Any, nets: ActorCritic, params: dict[str, Any],
                      cfg: Any, margin: int = 30) -> dict[str, Any]:
    """:func:`goal_value_report` of a training run (``cfg``: the whole TrainConfig)."""
    def act_fn(p, rng, obs):
        return act(nets, p, rng, obs)[0]

    return goal_value_report(env_resample, params, cfg.goal_value, learner(cfg).gamma,
                             learner(cfg).activation, act_fn, cfg.eval.num_envs, cfg.eval.seed,
                             margin)


def goal_value_report(env_resample: Any, params: dict[str, Any], gv_cfg: Any, gamma: float,
                      activation: str, act_fn: Any, episodes: int = 1024, seed: int = 2024,
                      margin: int = 30) -> dict[str, Any]:
    """𝒱 on the PPO policy's goal chasing (the metric before issue 8), and its calibration.

    First metric: for every reach of goal ``g_from`` at step ``t`` (with at least
    ``margin`` steps left) by the *sampling* policy, the next goal ``g_to`` is reached
    ``d`` steps later (return ``gamma^(d-1)``, 0 if not before the end); reports its
    correlation and mean absolute error with 𝒱(s_0, g_from, g_to) at the episode's
    first state, and the same for the critic at the reaching state, ``V(s_{t+1},
    g_to)``. Between ``s_0`` and ``t`` other goals were chased, so ``s_0`` does not
    determine where the agent stands at ``t``: a weak test of 𝒱. Under
    ``"calibration"``: :func:`goal_value_calibration` with the agent's rule
    ``gv_cfg.rule``, ``episodes // 4`` episodes of ``gv_cfg.length`` steps.

    Args:
        env_resample: the resample-mode goal env.
        params: ``{"policy", "value", "q", "goal_value"}``.
        gv_cfg: the :class:`~gcrl_ltl.goal_values.goal_value_train.GoalValueConfig` 𝒱 was fit with.
        gamma: the agent's discount.
        activation: hidden activation.
        act_fn: ``(params, rng, obs) -> action``, the PPO policy's samples.
        episodes, seed: of the evaluation.
        margin: see above.
    """
    goal_vectors = env_resample.goal_vectors
    length = gv_cfg.length

    def value_all(p, base_obs):
        return value_all_goals(p["value"], base_obs, goal_vectors, activation)

    data = jax.device_get(jax.jit(
        lambda rng: collect_goal_value_data(env_resample, act_fn, value_all, params, rng,
                                            episodes // 2, length)
    )(jax.random.key(seed + 1)))
    reward, goal = np.asarray(data.reward), np.asarray(data.goal)
    rows = []  # (n, t_reached_state, g_from, g_to, empirical return)
    for n in range(reward.shape[1]):
        hits = np.flatnonzero(reward[:, n] > 0)
        for i, t in enumerate(hits):
            if t + 1 >= length - margin:
                break
            nxt = hits[i + 1] if i + 1 < len(hits) else None
            ret = gamma ** (nxt - t - 1) if nxt is not None else 0.0
            rows.append((n, t + 1, goal[t, n], goal[t + 1, n], ret))
    calibration = goal_value_calibration(env_resample, params, gv_cfg.spec, gv_cfg.rule, gamma,
                                         activation, episodes // 4, length, seed + 2,
                                         gv_cfg.reach_within)
    if not rows:
        return {"events": 0, "calibration": calibration}
    n_idx, s_idx, g_from, g_to, ret = (np.asarray(c) for c in zip(*rows, strict=True))
    base0 = np.asarray(data.base_obs)[0, n_idx]
    gv = np.clip(np.asarray(goal_value_query(params["goal_value"], jnp.asarray(base0),
                                             jnp.asarray(g_from), jnp.asarray(g_to),
                                             goal_vectors, activation, gv_cfg.spec)), 0.0, 1.0)
    v_at = np.asarray(data.values)[s_idx, n_idx, g_to]
    return {"events": len(rows),
            "goal_value_vs_return_corr": round(_corr(gv, ret), 4),
            "goal_value_vs_return_mae": round(float(np.abs(gv - ret).mean()), 4),
            "critic_vs_return_corr": round(_corr(v_at, ret), 4),
            "goal_value_vs_critic_mae": round(float(np.abs(gv - np.clip(v_at, 0, 1)).mean()), 4),
            "goal_value_mean": round(float(gv.mean()), 4),
            "return_mean": round(float(ret.mean()), 4),
            "calibration": calibration}


def _fit(pred: np.ndarray, ret: np.ndarray) -> dict[str, float]:
    """Calibration of predictions against returns (NaN statistics for no pairs)."""
    if len(ret) == 0:
        nan = float("nan")
        return {"corr": nan, "mae": nan, "mean": nan, "return_mean": nan, "pairs": 0}
    return {"corr": round(_corr(pred, ret), 4), "mae": round(float(np.abs(pred - ret).mean()), 4),
            "mean": round(float(pred.mean()), 4), "return_mean": round(float(ret.mean()), 4),
            "pairs": int(len(ret))}


def _planner_values(params: dict[str, Any], base_obs: jax.Array, goal_vectors: jax.Array,
                    activation: str, spec: GoalValueSpec) -> list[Any]:
    """The place-aware planner's values (:class:`~planner.planning.places.Places`) at
    each of ``base_obs [K, B]``, as the agent computes them."""
    table = goal_value_table(params["value"], params["goal_value"], base_obs, goal_vectors,
                             activation, spec=spec)
    places = goal_value_places(params["goal_value"], base_obs, goal_vectors, table[..., 0, :],
                               activation, spec=spec)
    table, value, arrive, tie = (np.asarray(x) for x in (table, *places))
    start = start_place(spec, value.shape[1])
    return [planner_values(*row, start=start) for row in zip(table, value, arrive, tie,
                                                            strict=True)]


def _places_calibration(params: dict[str, Any], data: Any, legs: Any, ls: Any, pair: np.ndarray,
                        gamma: float, goal_vectors: jax.Array, activation: str,
                        spec: GoalValueSpec, reach_within: int = 0) -> dict[str, Any]:
    """The values the place-aware planner weighs legs by, against the measured returns.

    ``goal_value_places``: at every leg start ``s`` (the pairs of ``goal_value``), the
    value of the leg to ``g_j`` from the place of ``g_i`` reached from ``s``.
    ``chained_pairwise`` / ``chained_places``: from each episode's first state, every
    leg after the second one (the legs a plan made once at the start weighs from where
    earlier legs have brought the agent), by the pairwise 𝒱(s_0, g_{k-1}, g_k) and by
    the places reached leg after leg (:meth:`planner.planning.places.Places.after`).
    """
    base = jnp.asarray(data.base_obs[ls.t[pair], ls.n[pair]])
    at_start = [v.row(v.after((v.start,), int(gi)))[int(gj)] for v, gi, gj in zip(
        _planner_values(params, base, goal_vectors, activation, spec), ls.g_from[pair],
        ls.g_to[pair], strict=True)]
    out = {"goal_value_places": _fit(np.clip(at_start, 0.0, 1.0), ls.ret[pair])}
    first = _planner_values(params, jnp.asarray(data.base_obs[0]), goal_vectors, activation, spec)
    pairwise, chained, ret = [], [], []
    for n, values in enumerate(first):
        goals = legs.goal[legs.n == n].tolist()
        steps = (legs.end - legs.start + 1)[legs.n == n].tolist()
        reached = legs.reached[legs.n == n].tolist()
        where = (values.start,)
        for k, g in enumerate(goals):
            if k >= 2:
                pairwise.append(values.pairs(goals[k - 1], g))
                chained.append(values.row(where)[g])
                ret.append(leg_return(reached[k], steps[k], gamma, reach_within))
            where = values.after(where, g)
    ret = np.asarray(ret)
    out["chained_pairwise"] = _fit(np.clip(pairwise, 0.0, 1.0), ret)
    out["chained_places"] = _fit(np.clip(chained, 0.0, 1.0), ret)
    return out


def goal_value_calibration(env_resample: Any, params: dict[str, Any], spec: GoalValueSpec,
                           rule: str, gamma: float, activation: str = "relu",
                           num_envs: int = 256, length: int = 75,
                           seed: int = 2025, reach_within: int = 0) -> dict[str, Any]:
    """𝒱 against the returns the agent measures, leg by leg (module docstring).

    The agent acts by ``rule`` (``q_argmax`` / ``policy_mode``, deterministic, as the
    LTL agent; ``sample`` for the PPO policy) in ``num_envs`` resample-mode episodes of
    ``length`` steps from fresh resets. With ``reach_within`` (``GoalValueConfig``), legs
    that fail count with return 0.

    Returns:
        ``{"rule", "goal_value", "goal_value_from_start"[, "goal_value_places",
        "chained_pairwise", "chained_places"], "critic_at_arrival", "first_step_critic"[,
        "first_step_goal_value"]}``: each ``{"corr", "mae",
        "mean", "return_mean", "pairs"}``. ``goal_value`` is 𝒱(s, g_i, g_j) at every
        leg start ``s`` (an episode's first state, or the state where the previous
        goal was reached: where a replanning agent queries it) against the return of
        the leg to ``g_j`` after the one to ``g_i``; ``goal_value_from_start`` only
        at episodes' first states; ``goal_value_places`` and ``chained_*`` (where 𝒱
        locates places) what the place-aware planner weighs the legs by
        (:func:`_places_calibration`); ``critic_at_arrival`` is ``V(s', g_j)`` at the state
        ``s'`` where ``g_i`` is reached (Eq. 5's target); ``first_step_*`` compare the
        critic ``V(s, g_i)`` (and 𝒱(s, -1, g_i)) with the return of the leg to ``g_i``.
    """
    goal_vectors = jnp.asarray(env_resample.goal_vectors)
    act_fn = rule_act_fn(rule, lambda p, rng, obs: act_policy(p, rng, obs), activation)

    def value_all(p, base_obs):
        return value_all_goals(p["value"], base_obs, goal_vectors, activation)

    def act_policy(p, rng, obs):  # the PPO policy's samples (categorical logits)
        logits = jnp.asarray(nn_apply(p["policy"], obs, activation))
        return jax.random.categorical(rng, logits).astype(jnp.int32)

    data = jax.device_get(jax.jit(
        lambda rng: collect_goal_value_data(env_resample, act_fn, value_all, params, rng,
                                            num_envs, length))(jax.random.key(seed)))
    legs = find_legs(data.reward, data.goal, data.ended, reach_within)
    ls = leg_samples(legs, length, gamma, np.random.default_rng(seed), states_per_leg=1,
                     from_here=True, reach_within=reach_within)
    pair, here = ls.g_from >= 0, ls.g_from < 0
    base = jnp.asarray(data.base_obs[ls.t, ls.n])
    gv = np.asarray(jax.jit(lambda b, f, t: goal_value_query(
        params["goal_value"], b, f, t, goal_vectors, activation, spec))(
        base[pair], jnp.asarray(ls.g_from[pair]), jnp.asarray(ls.g_to[pair])))
    gv = np.clip(gv, 0.0, 1.0)
    from_start = ls.t[pair] == 0
    out: dict[str, Any] = {"rule": rule, "episodes": num_envs, "length": length, "seed": seed,
                           "goal_value": _fit(gv, ls.ret[pair]),
                           "goal_value_from_start": _fit(gv[from_start],
                                                         ls.ret[pair][from_start])}
    if has_places(spec):
        out.update(_places_calibration(params, data, legs, ls, pair, gamma, goal_vectors,
                                       activation, spec, reach_within))
    v_arr = np.clip(data.values[ls.arrival[pair], ls.n[pair], ls.g_to[pair]], 0.0, 1.0)
    out["critic_at_arrival"] = _fit(v_arr, ls.ret[pair])
    v_first = np.clip(data.values[ls.t[here], ls.n[here], ls.g_to[here]], 0.0, 1.0)
    out["first_step_critic"] = _fit(v_first, ls.ret[here])
    if spec.input != "concat":
        gv_here = np.asarray(goal_value_query(params["goal_value"], base[here],
                                              jnp.asarray(ls.g_from[here]),
                                              jnp.asarray(ls.g_to[here]), goal_vectors,
                                              activation, spec))
        out["first_step_goal_value"] = _fit(np.clip(gv_here, 0.0, 1.0), ls.ret[here])
    return out
