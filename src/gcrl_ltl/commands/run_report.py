"""What ``gcrl-ltl run`` prints about a run, worded for the kind of task.

The kind is read from the plan the agent follows (:attr:`planner.Plan.kind`):

* ``"finite"``: the plan ends at an accepting node and stays there (``F(a & F b)``,
  ``!a U b``, ``F a & G !d``). A finite episode can settle it: success and the steps
  it took.
* ``"repeat"``: the plan has a cycle of goals to visit forever (``GF a & GF b``,
  ``GF(a & XF b) & G !c``). No finite episode satisfies it; what an episode shows is
  the number of rounds completed (visits of the automaton's accepting states) and
  whether the safety part was broken.
* ``"hold"``: the plan ends by keeping propositions true forever (``FG a``). What an
  episode shows is how long it held them at its end (the final stretch inside).
"""

from __future__ import annotations

from typing import Any

import numpy as np

VERDICTS = {1: "satisfied", 0: "undecided", -1: "violated"}
SHOWN = 20
"""Episodes listed one per line (the first ones); the summary covers all."""


def _names(mask: int, props: tuple[str, ...]) -> str:
    return " & ".join(p for i, p in enumerate(props) if mask >> i & 1)


def danger_rule(plan: Any, blocks_exactly: bool, shields: bool = False) -> list[str]:
    """A line saying how the agent keeps off the propositions the plan avoids, where it
    has any to avoid and blocks by its label model (``LTLAgent.blocks_exactly``);
    ``shields``: the model blocks besides Fig. 5's rule (``AgentEnv.combines``)."""
    avoids = plan.hold_avoid or any(step.avoid or step.target_neg
                                    for step in (*plan.prefix, *plan.cycle))
    if not (blocks_exactly and avoids):
        return []
    if shields:
        return ["danger rule: Fig. 5's (σ), and the moves that the agent's label model sees "
                "entering an avoided proposition before the target are blocked besides"]
    return ["danger rule: the moves that enter an avoided proposition are blocked (the "
            "agent's label model)"]


def report(result: Any, seed: int) -> list[str]:
    """The lines printed after the plan: one per episode (the first :data:`SHOWN`)
    and a summary over all of them.

    Args:
        result: a :class:`gcrl_ltl.acting.agent.RunResult` (``success``, ``steps``,
            ``verdicts``, ``accepting_visits``, ``discounted_return``, ``ended`` ``[N]``;
            ``traces`` ``[K, T + 1, P]``; ``plans``).
        seed: the seed the run used (printed).
    """
    plan = result.plans[0]
    kind = plan.kind
    n = len(result.verdicts)
    horizon = result.traces.shape[1] - 1
    verdicts = np.asarray(result.verdicts)
    violated = verdicts < 0
    ended = np.asarray(result.ended)
    lines = []
    for i in range(min(n, SHOWN)):
        verdict = VERDICTS[int(verdicts[i])]
        visits = int(result.accepting_visits[i])
        span = (f"{horizon} steps" if ended[i] < 0 else
                f"{int(ended[i])} steps, when the env ended the episode")
        if kind == "finite":
            what = (f"success after {int(result.steps[i])} steps" if result.success[i]
                    else f"no success ({verdict} after {span})")
        elif kind == "repeat":
            what = ("violated (no more rounds count)" if violated[i] else
                    f"{visits} rounds of the cycle completed in {span}")
        else:
            held = _names(plan.hold_stay, plan.props)
            what = ("violated" if violated[i] else
                    f"held {held} for the last {visits} of {span}" if visits
                    else f"not holding {held} at the end of {span}")
        lines.append(f"episode {i}: {what}")
    if n > SHOWN:
        lines.append(f"... ({n - SHOWN} more)")
    over = f"over {n} episode(s) of at most {horizon} steps, seed {seed}"
    visits = np.asarray(result.accepting_visits)
    if kind == "finite":
        steps = np.asarray(result.steps)[np.asarray(result.success, bool)]
        mean_steps = f"{steps.mean():.1f}" if steps.size else "-"
        lines.append(f"success rate {result.success_rate:.3f}, mean steps to success "
                     f"{mean_steps}, discounted return {result.mean_discounted_return:.3g} "
                     f"{over}")
    elif kind == "repeat":
        lines.append(f"rounds per episode {visits.mean():.2f} (median {np.median(visits):g}), "
                     f"violated {violated.mean():.3f} {over}")
    else:
        held = _names(plan.hold_stay, plan.props)
        lines.append(f"steps holding {held} at the end {visits.mean():.1f} (median "
                     f"{np.median(visits):g}), holding at the end {np.mean(visits > 0):.3f}, "
                     f"violated {violated.mean():.3f} {over}")
    if (ended >= 0).any():
        lines.append(f"{int((ended >= 0).sum())} of {n} episode(s) ended by the env before "
                     f"the timeout (unhealthy or NaN states: the Ant fell), each judged on its "
                     f"states until then")
    return lines
