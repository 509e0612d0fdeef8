"""The LTL agent with the shipped ZoneEnv weights on a fixed layout (primitives + agent + 𝒱)."""

import jax
import jax.numpy as jnp
import numpy as np

from gcrl_ltl.acting.agent import LTLAgent

# zone i has colour ("j", "r", "w", "y")[i // 2]
ZONES = [[-1.5, 1.5], [1.6, -1.4], [1.5, 1.5], [-1.4, -1.6],
         [0.0, 1.6], [0.1, -1.7], [-1.7, 0.0], [1.7, 0.1]]


def test_zones_agent_reaches_then_avoids_on_a_fixed_layout():
    agent = LTLAgent.load("zones")
    base = agent.env.env  # the ZoneEnv under the primitive actions
    state = base.reset_to(jax.random.PRNGKey(0), jnp.asarray(ZONES), jnp.zeros(2),
                          jnp.float32(0.3))
    batch = jax.tree.map(lambda x: jnp.stack([x, x]), state)
    result = agent.run_tasks(["F(r & F j)", "!y U r"], initial_state=batch, timeout=600)
    print(result.verdicts, result.steps, result.plans[0].describe())
    assert result.success.all()
    props = agent.props
    first_r = [int(np.argmax(t[:, props.index("r")])) for t in result.traces]
    assert result.traces[0][first_r[0]:, props.index("j")].any()  # j after r
    assert not result.traces[1][: first_r[1], props.index("y")].any()  # no y before r
    assert result.positions.shape == (2, 601, 2)
