"""The reach-avoid rule of Fig. 5 (paper Sec. 3.3, App. G.3) as a pure JAX function.

One decision for one environment state, vmapped by the agent over episodes.
Proposition sets are bit masks over the environment's propositions (bit ``i``
= proposition ``i``), exactly as the planner hands them over.

Rule, with ``J`` the positive literals of the target region, ``K`` the
propositions to avoid and ``σ`` the danger threshold:

* ``k = argmax_{k ∈ K} V(s, g_k)``; if ``K`` is empty or ``V(s, g_k) < σ``, take
  the goal-reaching action ``t = argmax_a min_{j ∈ J} Q(s, g_j, a)``;
* otherwise the dangerous action is ``d = argmax_a Q(s, g_k, a)``, the safe
  action ``s = argmin_a Q(s, g_k, a)`` and the blocked goal-reaching action
  ``t = argmax_{a ≠ d} min_j Q(s, g_j, a)``; actions whose ``Q(s, g_k', a) ≥ σ``
  for any danger ``g_k'`` within reach are blocked too (two copies of a letter
  next to the agent). Discrete environments take ``t``;
  continuous ones (primitives) combine ``s + t``.

``K`` is the avoid set of the node being left (its self-loop's negative
literals) plus, once the agent is close to the target (``min_j V(s, g_j) ≥ σ``),
the target's own negative literals (App. G.3, targets ``∧ g_j ∧ ∧ ¬g_l``).

Targets without positive literals (``¬a`` while standing in ``a``) are pursued
by leaving their negative regions: ``t = argmin_a max_l Q(s, g_l, a)``. A node
whose self-loop requires staying inside ``g`` (positive self-loop literals,
e.g. ``FG a``) with no target to pursue moves toward ``g``. With nothing to
pursue at all (a ``true`` target) the agent takes action 0.

With a label model (``enters``, :mod:`gcrl_ltl.goal_values.next_labels`) the blocked
actions are exactly those that enter a danger before the target (within each of the
model's horizons, a danger entered and the target not), whatever σ; of the moves about
as good as the best the one with the lowest ``Q(s, g_k, a)`` is taken, and the env
steps the blocked goal action alone (no "s + t"): thresholds on ``Q ≈ γ^steps`` cannot
tell a move onto a danger from a move beside it when the learned Q errs by more than
``1 − γ``, and on a robot with momentum the danger shows only over several steps. With
``shield`` (envs that combine actions) Fig. 5's rule stays as it is and the model's
entering moves are blocked besides; where the free move would enter a danger, the
blocked goal action is taken alone.

*Holding* (App. G.3's "stay within", ``hold=True``): the agent is inside the
stay region ``g`` of its plan's hold (``FG g``) and must remain there. The
decision says ``holding``, so that an env that can hold still does so
(:mod:`gcrl_ltl.acting.holding`): standing still inside ``g`` cannot enter a danger,
so holding overrides the danger rule there. For an env that cannot, the goal
action steps towards ``g`` (``t = argmax_a min_{g} score(g, a)``) unless the
danger rule fires.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp


class Decision(NamedTuple):
    """Outcome of the rule for one state.

    Attributes:
        goal_action: int32 ``t``, the (possibly blocked) goal-reaching action.
        safe_action: int32 ``s``, the action that moves away from the danger.
        avoiding: bool, True when the danger rule fired (``V(s, g_k) ≥ σ``).
        holding: bool, the agent holds inside its stay region (``hold``).
        combined: bool, an env that can should take Fig. 5's combined action ``s + t``
            (the danger rule fired and blocks by thresholds; with a label model the
            blocked goal action alone avoids the danger).
    """

    goal_action: jax.Array
    safe_action: jax.Array
    avoiding: jax.Array
    holding: jax.Array | bool = False
    combined: jax.Array | bool = False


def mask_to_bool(mask: jax.Array, num_props: int) -> jax.Array:
    """Bits of an int32 mask as a bool vector ``[num_props]``."""
    return ((mask >> jnp.arange(num_props, dtype=jnp.int32)) & 1).astype(bool)


def untried_first(score: jax.Array, tried: jax.Array) -> jax.Array:
    """``[A]`` scores that rank actions by how often they were tried (fewest first), then
    by ``score`` ``[A]``: each try costs more than the whole spread of the scores, so that
    a softmax over them (temperature ≤ 1) also keeps to the least tried actions."""
    spread = jnp.max(score) - jnp.min(score) + 1.0
    return score - spread * tried.astype(score.dtype)


def reach_avoid(
    q: jax.Array,
    v: jax.Array,
    target_pos: jax.Array,
    target_neg: jax.Array,
    avoid: jax.Array,
    stay: jax.Array,
    sigma: float | jax.Array,
    rng: jax.Array | None = None,
    temperature: float | jax.Array = 0.0,
    danger_from_q: bool = False,
    hold: jax.Array | bool = False,
    explore: jax.Array | None = None,
    relative: float | None = None,
    tried: jax.Array | None = None,
    enters: jax.Array | None = None,
    shield: bool = False,
) -> Decision:
    """Fig. 5 for one state.

    Args:
        q: ``[P, A]`` Q(s, g, a) for every proposition g and action a.
        v: ``[P]`` V(s, g) for every proposition g.
        target_pos: int32 mask of the target's positive literals ``J``.
        target_neg: int32 mask of the target's negative literals.
        avoid: int32 mask of propositions to avoid while travelling.
        stay: int32 mask of propositions the agent must stay within.
        sigma: danger threshold σ.
        rng: PRNG key, used when ``temperature > 0``.
        temperature: 0 takes Fig. 5's argmax for the blocked action ``t``; above 0,
            ``t`` is drawn from ``softmax(score / temperature)`` over the actions
            other than ``d``. A deterministic ``t`` can trap a discrete agent in a
            two-cell loop (step next to the danger, get blocked, step back, repeat);
            a little randomness only where the danger rule fires breaks such loops.
        danger_from_q: measure the danger of ``g_k`` by ``max_a Q(s, g_k, a)`` (the
            value of the greedy policy the agent executes) instead of the critic
            ``V(s, g_k)`` of the stochastic training policy, which can sit below σ
            right next to ``g_k``.
        hold: the agent is inside its stay region ``stay`` and the plan wants it to
            remain there (see the module docstring); False: Fig. 5 as before.
        explore: bool; where True, the goal action too is drawn from
            ``softmax(score / temperature)`` (and the blocked one from the actions
            other than ``d``): an executing agent whose detours keep failing breaks
            out of the deterministic loop. Needs ``rng``.
        relative: a ratio ``r ≥ 1``; block an action for a danger ``g_k`` only where
            it does not lead to the target clearly sooner than to ``g_k``,
            ``r · Q(s, g_k, a) ≥ score(a)`` (Q scores, ``Q ≈ γ^steps``: ``r = γ^-h``
            asks the target to be ``h`` steps nearer): a move onto a target cell next to
            a danger (``Q(s, g_k, a)`` above σ, yet one step below the target's) stays
            allowed. None: Fig. 5's blocking of ``d`` and of every ``Q(s, g_k', a) ≥ σ``.
        tried: int ``[A]``, how often each action was already taken from this very
            state while pursuing this target (see :func:`untried_first`): among the
            actions not blocked, the less tried ones come first, then the score. A
            memoryless rule that takes the same action in the same state again is in
            a loop (a blocked goal action and the way back alternating). Only for targets
            with positive literals; None: no memory.
        enters: ``[P, A, K]`` (or ``[P, A]``, one horizon) probability that action ``a``
            enters ``g`` within each of ``K`` increasing horizons
            (:mod:`gcrl_ltl.goal_values.next_labels`). Given, the danger rule blocks
            exactly the actions that enter a danger before the target (at some horizon
            a danger with probability ≥ ½ and the target below ½; without ``shield``,
            ``relative`` and σ's blocking are not used; the target's negative literals
            count at any distance) and fires where the free goal action would; a move
            past a danger stays allowed.
        shield: with ``enters``, keep Fig. 5's rule (σ, ``s + t``) and block besides
            what the model sees entering a danger (where the model blocks the free
            goal action, the blocked goal action alone is taken); False: the model
            replaces Fig. 5's blocking.

    Returns:
        The :class:`Decision`.
    """
    num_props, num_actions = q.shape
    pos = mask_to_bool(target_pos, num_props)
    neg = mask_to_bool(target_neg, num_props)
    stay_b = mask_to_bool(stay, num_props)
    big = jnp.float32(1e9)

    has_pos = pos.any()
    # Score each action for reaching the target region (min over its goals).
    reach_score = jnp.min(jnp.where(pos[:, None], q, big), axis=0)
    # No positive literal: leave the negative regions, else move toward "stay".
    leave_score = -jnp.max(jnp.where(neg[:, None], q, -big), axis=0)
    stay_score = jnp.min(jnp.where(stay_b[:, None], q, big), axis=0)
    fallback = jnp.where(
        neg.any(), leave_score, jnp.where(stay_b.any(), stay_score, jnp.zeros(num_actions))
    )
    score = jnp.where(has_pos, reach_score, fallback)
    if enters is not None:
        # with exact blocking, of the moves about as good as the best (within ``relative``)
        # take the one farthest from the dangers: a shortest route that does not pass them
        exact = mask_to_bool(avoid, num_props) | (neg & has_pos)
        near_danger = jnp.max(jnp.where(exact[:, None], q, -big), axis=0)
        lead = relative or 1.0
        as_good = (score * lead >= jnp.max(score)) & exact.any() & has_pos
        score = jnp.where(as_good, jnp.max(score) + 2.0 - near_danger, score)
    # the memory ranks moves towards a target only (none once the task asks for nothing)
    ranked = score if tried is None else jnp.where(has_pos, untried_first(score, tried), score)

    near_target = has_pos & (jnp.min(jnp.where(pos, v, big)) >= sigma)
    danger_set = mask_to_bool(avoid, num_props) | (neg & near_target)
    v_danger = jnp.maximum(v, q.max(axis=1)) if danger_from_q else v
    danger_v = jnp.where(danger_set, v_danger, -big)
    k = jnp.argmax(danger_v)
    avoiding = danger_v[k] >= sigma

    # Fig. 5's thresholds: d, s and the blocked actions
    fig5_dangerous = jnp.argmax(q[k])
    fig5_safe = jnp.argmin(q[k])
    # Besides d, block every action whose own Q towards any danger within reach is ≥ σ
    # (a second copy of the danger next to the agent); never fires for log-π scores.
    close = danger_set & (v_danger >= sigma)
    toward = (relative * q >= score[None, :]) if relative else jnp.ones_like(q, bool)
    into = jnp.any(close[:, None] & (q >= sigma) & toward, axis=0)
    fig5_blocked = ((jnp.arange(num_actions) == fig5_dangerous) & toward[k]) | into
    combined = avoiding  # Fig. 5's "s + t" for envs that combine actions
    dangerous, safe, blocked_actions = fig5_dangerous, fig5_safe, fig5_blocked
    danger_of = jnp.max(jnp.where(close[:, None], q, -big), axis=0)
    if enters is not None:  # the label model: block what enters a danger before the target
        within = enters if enters.ndim == 3 else enters[..., None]  # [P, A, K]
        danger_by = jnp.max(jnp.where(exact[:, None, None], within, 0.0), axis=0)  # [A, K]
        target_by = jnp.where(has_pos, jnp.min(jnp.where(pos[:, None, None], within, 1.0),
                                                axis=0), 0.0)
        enters_danger = ((danger_by >= 0.5) & (target_by < 0.5)).any(axis=-1)
        danger_of = danger_by.mean(axis=-1)  # the sooner and likelier, the worse
        free_enters = enters_danger[jnp.argmax(ranked)]  # the free move would enter one
        if explore is not None:  # a random walk out of a loop still enters no danger
            free_enters = free_enters | (explore & enters_danger.any())
        if shield:  # Fig. 5 as without the model, and what the model sees entering blocked
            blocked_actions = fig5_blocked | enters_danger
            avoiding = avoiding | free_enters
            combined = combined & ~free_enters
        else:  # the model alone decides
            blocked_actions, avoiding, combined = enters_danger, free_enters, False
            dangerous, safe = jnp.argmax(danger_of), jnp.argmin(danger_of)
    # Everything blocked (dangers on several sides): only the least dangerous moves remain.
    least = (danger_of > jnp.min(danger_of)) | (jnp.arange(num_actions) == dangerous)
    least = jnp.where(least.all(), jnp.arange(num_actions) == dangerous, least)
    blocked_actions = jnp.where(blocked_actions.all(), least, blocked_actions)
    blocked = jnp.where(blocked_actions, -big, ranked)
    if isinstance(temperature, float | int):
        if temperature > 0 and rng is not None:
            around = jax.random.categorical(rng, blocked / temperature)
        else:
            around = jnp.argmax(blocked)
    else:  # a traced temperature (per episode)
        drawn = jax.random.categorical(rng, blocked / jnp.maximum(temperature, 1e-6))
        around = jnp.where(temperature > 0, drawn, jnp.argmax(blocked))
    if explore is not None:  # draw the goal action too (a random walk out of a loop)
        k1, k2 = jax.random.split(rng)
        t = jnp.maximum(jnp.asarray(temperature, jnp.float32), 1e-6)
        around = jnp.where(explore, jax.random.categorical(k1, blocked / t), around)
        free = jnp.where(explore, jax.random.categorical(k2, ranked / t), jnp.argmax(ranked))
    else:
        free = jnp.argmax(ranked)
    holding = jnp.asarray(hold) & stay_b.any()
    goal_action = jnp.where(avoiding, around,
                            jnp.where(holding, jnp.argmax(stay_score), free))
    return Decision(goal_action.astype(jnp.int32), safe.astype(jnp.int32), avoiding, holding,
                    jnp.asarray(combined))
