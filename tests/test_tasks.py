"""Task samplers: determinism, parsability, and the LTL2Action shape and ranges."""

import functools

import pytest

from gcrl_ltl.evaluation.tasks import FAMILIES, sample_tasks

ltl = pytest.importorskip("planner.ltl")

LETTERS = tuple("abcdefghijkl")
ZONES = ("j", "r", "w", "y")


def conjuncts(f):
    if isinstance(f, ltl.And):
        return conjuncts(f.left) + conjuncts(f.right)
    return [f]


def sequence_terms(f):
    """F(t1 & F(t2 & ... F(tk))) -> [t1, ..., tk]."""
    assert isinstance(f, ltl.Finally), f
    if isinstance(f.arg, ltl.And) and isinstance(f.arg.right, ltl.Finally):
        return [f.arg.left, *sequence_terms(f.arg.right)]
    return [f.arg]


def until_levels(f):
    """!p1 U (q1 & (!p2 U ... (!pk U qk))) -> [(p1, q1), ..., (pk, qk)]."""
    assert isinstance(f, ltl.Until) and isinstance(f.left, ltl.Not), f
    avoid = f.left.arg.name
    if isinstance(f.right, ltl.Prop):
        return [(avoid, f.right.name)]
    assert isinstance(f.right, ltl.And)
    return [(avoid, f.right.left.name), *until_levels(f.right.right)]


def term_props(t):
    if isinstance(t, ltl.Prop):
        return {t.name}
    assert isinstance(t, ltl.Or) and isinstance(t.left, ltl.Prop) and isinstance(t.right, ltl.Prop)
    return {t.left.name, t.right.name}


@functools.cache
def _props(family):
    """The propositions a family's formulas are drawn over: its env's (LetterWorld's for
    the generic samplers)."""
    env = FAMILIES[family].env
    if env in (None, "letters"):
        return LETTERS
    if env == "zones":
        return ZONES
    import envs_mjx

    return tuple(envs_mjx.make(env).propositions)


@pytest.mark.parametrize("family", [f for f in FAMILIES if f != "fixed"])
def test_every_family_parses_and_is_reproducible(family):
    props = _props(family)
    tasks = sample_tasks(family, 20, props, seed=3)
    assert tasks == sample_tasks(family, 20, props, seed=3)
    assert tasks[:5] == sample_tasks(family, 5, props, seed=3)
    for task in tasks:
        assert set(ltl.atomic_propositions(ltl.parse(task))) <= set(props)
    if FAMILIES[family].sampler.__name__ != "fixed_sampler" and (
            family != "zones_omega_stability"):  # fixed formulas; FG a: only 4 formulas exist
        assert tasks != sample_tasks(family, 20, props, seed=4)


def test_partially_ordered_ranges_and_terms():
    depths, conjs, disjunctions = set(), set(), 0
    for task in sample_tasks("partially_ordered", 300, LETTERS, seed=0):
        seqs = conjuncts(ltl.parse(task))
        conjs.add(len(seqs))
        for seq in seqs:
            terms = sequence_terms(seq)
            depths.add(len(terms))
            disjunctions += sum(isinstance(t, ltl.Or) for t in terms)
            for t1, t2 in zip(terms, terms[1:], strict=False):
                assert not term_props(t1) & term_props(t2)  # consecutive terms disjoint
    assert depths == {1, 2, 3, 4, 5} and conjs == {1, 2, 3, 4}
    assert disjunctions > 0


@pytest.mark.parametrize("family, depth, conj", [("depth_15", 15, 4), ("conjunctions_12", 5, 12)])
def test_out_of_distribution_suites(family, depth, conj):
    assert FAMILIES[family].timeout == 225
    depths, conjs = set(), set()
    for task in sample_tasks(family, 200, LETTERS, seed=1):
        seqs = conjuncts(ltl.parse(task))
        conjs.add(len(seqs))
        depths.update(len(sequence_terms(s)) for s in seqs)
    assert max(depths) == depth and min(depths) == 1
    assert max(conjs) == conj and min(conjs) == 1


def test_avoidance_ranges_and_distinct_props():
    depths, conjs = set(), set()
    for task in sample_tasks("avoidance", 300, LETTERS, seed=0):
        parts = conjuncts(ltl.parse(task))
        conjs.add(len(parts))
        used = []
        for part in parts:
            levels = until_levels(part)
            depths.add(len(levels))
            used += [p for level in levels for p in level]
        assert len(used) == len(set(used))
    assert depths == {1, 2, 3} and conjs == {1, 2}


def test_params_override_and_errors():
    for task in sample_tasks("partially_ordered", 50, LETTERS, 0, max_depth=2, max_conjunctions=1):
        assert len(sequence_terms(ltl.parse(task))) <= 2
    assert sample_tasks("fixed", 2, LETTERS, 0, formula="GF a") == ["GF a", "GF a"]
    with pytest.raises(ValueError, match="partially_ordered"):
        sample_tasks("nope", 1, LETTERS, 0)
    with pytest.raises(ValueError, match="too few"):
        sample_tasks("avoidance", 1, LETTERS[:8], 0)
    with pytest.raises(ValueError):
        sample_tasks("zones_chaining", 1, ZONES[:3], 0)


def test_zone_families_shape_and_timeouts():
    timeouts = {f: FAMILIES[f].timeout for f in FAMILIES if FAMILIES[f].env == "zones"}
    assert timeouts == {"zones_avoidance": 1000, "zones_avoid_more": 1000,
                        "zones_chaining": 2000, "zones_omega_loop": 1500,
                        "zones_omega_stability": 1500}
    assert FAMILIES["partially_ordered"].timeout == 75 and FAMILIES["avoidance"].timeout == 75
    for task in sample_tasks("zones_avoidance", 20, ZONES, 0):
        levels = until_levels(ltl.parse(task))
        assert len(levels) == 2 and len({p for lv in levels for p in lv}) == 4
    for task in sample_tasks("zones_omega_loop", 20, ZONES, 0):
        assert len(ltl.atomic_propositions(ltl.parse(task))) == 3


def test_among_restricts_the_propositions_drawn():
    # `among` keeps a sampler to some of the agent's propositions (the Ant's validation
    # suite draws only rooms whose centre is reachable); a name the agent lacks is an error.
    tasks = sample_tasks("partially_ordered", 200, LETTERS, 0, among=tuple("abcde"))
    used = {p for t in tasks for p in ltl.atomic_propositions(ltl.parse(t))}
    assert used == set("abcde")
    with pytest.raises(ValueError, match="among= names z"):
        sample_tasks("partially_ordered", 1, LETTERS, 0, among=("a", "z"))


def test_the_ant_validation_suite_avoids_the_obstacle_rooms():
    import envs_mjx
    from envs_mjx import ant16rooms as A

    props = tuple(envs_mjx.make("ant16rooms").propositions)
    blocked = {f"room_{r}_{c}" for r, c in A.OBSTACLE_ROOMS}
    tasks = sample_tasks("ant16_validation", 300, props, 0)
    used = {p for t in tasks for p in ltl.atomic_propositions(ltl.parse(t))}
    assert blocked & set(props) == blocked and not used & blocked
    assert len(used) == len(props) - len(blocked)
    assert {len(sequence_terms(ltl.parse(t))) for t in tasks} == {2, 3}
