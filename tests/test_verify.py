"""The exhaustive differential checker (planner.verify) and the CI share of its sweep.

The checker's parts are checked against the plain references (``holds``,
``accepts``); a planted bug in a translation step is reported at that step; then
every stage of the translation is compared with the formula on every lasso word up
to a bound, for the Dwyer, Etessami–Holzmann and Somenzi–Bloem patterns, their
instances, random formulas and the shared formula set. The release sweep
(20 000 formulas) is marked slow.
"""

from __future__ import annotations

import itertools
import os
import random

import numpy as np
import pytest
from hypothesis import given, settings
from ltl_strategies import PROPS, formulas
from planner_data import shared_formulas

from planner.automata import accepts, translate
from planner.automata import translation as translation_module
from planner.automata.buchi import Buchi
from planner.automata.tgba import TGBA
from planner.automata.translation import stages
from planner.formulas import Formula, atomic_propositions, holds, parse
from planner.formulas.families import (
    DWYER,
    SCOPES,
    dwyer,
    etessami_holzmann,
    instances,
    pattern_formulas,
    random_formula,
    somenzi_bloem,
)
from planner.verify import check, counterexample, default_bound
from planner.verify.acceptance import Acceptor, tgba_accepts, vwaa_accepts
from planner.verify.semantics import truth
from planner.verify.sweep import run, sweep_formulas
from planner.verify.words import LassoBatch, count_words, lasso_words, max_length_for


def names(letter: int, props: tuple[str, ...]) -> set[str]:
    return {p for i, p in enumerate(props) if letter >> i & 1}


def omega_word(prefix: list[int], cycle: list[int], length: int) -> tuple[int, ...]:
    """The first ``length`` letters of ``prefix · cycle^ω``."""
    return tuple(itertools.islice(itertools.chain(prefix, itertools.cycle(cycle)), length))


# ------------------------------------------------------------------ words


@pytest.mark.parametrize(("n", "bound"), [(0, 4), (1, 6), (2, 4), (3, 3)])
def test_canonical_words_are_distinct_and_cover_every_lasso(n: int, bound: int) -> None:
    words = [b.word(w) for b in lasso_words(n, bound) for w in range(b.size)]
    assert len(words) == count_words(n, bound)
    # Two lassos of length <= L are the same omega-word iff they agree on 2L letters.
    spelled = {omega_word(p, c, 2 * bound + 2) for p, c in words}
    assert len(spelled) == len(words)
    m = 1 << n
    for total in range(1, bound + 1):  # every lasso of length <= L is one of them
        for j in range(1, total + 1):
            for seq in itertools.product(range(m), repeat=total):
                assert omega_word(list(seq[:total - j]), list(seq[total - j:]),
                                  2 * bound + 2) in spelled


def test_bounds() -> None:
    assert [count_words(2, k) for k in range(1, 5)] == [4, 28, 172, 928]
    assert max_length_for(3, 2000) == 3 and max_length_for(0, 10) == 8
    assert [default_bound(n) for n in range(9)] == [8, 8, 5, 4, 3, 3, 3, 2, 2]


# -------------------------------------------------------------- references


def random_batch(rng: random.Random, n_props: int, size: int) -> LassoBatch:
    i, j = rng.randint(0, 3), rng.randint(1, 3)
    letters = np.array([[rng.getrandbits(n_props) for _ in range(i + j)] for _ in range(size)])
    return LassoBatch.of_words(i, letters)


@settings(max_examples=150, deadline=None)
@given(formulas())
def test_batch_semantics_and_vwaa_tgba_acceptance_equal_holds(f: Formula) -> None:
    batch = random_batch(random.Random(str(f)), len(PROPS), 24)
    expected = [holds(f, [names(x, PROPS) for x in p], [names(x, PROPS) for x in c])
                for p, c in map(batch.word, range(batch.size))]
    assert truth(f, batch, PROPS).tolist() == expected
    s = stages(f, PROPS)
    assert vwaa_accepts(s.vwaa, batch).tolist() == expected
    assert tgba_accepts(s.tgba, batch).tolist() == expected


@settings(max_examples=100, deadline=None)
@given(formulas())
def test_batch_acceptance_equals_accepts(f: Formula) -> None:
    rng = random.Random(str(f))
    b = translate(f, PROPS)
    edges = list(b.edges)
    if edges and rng.random() < 0.5:  # a mutant, so that rejections are exercised too
        edges.pop(rng.randrange(len(edges)))
    b = Buchi(b.props, b.n_states, b.init, b.accepting, tuple(edges))
    batch = random_batch(rng, len(PROPS), 24)
    expected = [accepts(b, *batch.word(w)) for w in range(batch.size)]
    assert Acceptor.of_buchi(b)(batch).tolist() == expected


def test_generalised_acceptance_needs_every_set_in_one_component() -> None:
    # 0 loops on a with set 0 and on b with set 1: GFa & GFb. 1 and 2 are two
    # components, one visiting each set: accepting nothing, though both sets are seen.
    t = (0, 0)
    g = TGBA(("a", "b"), 3, 0, 2, ((0, 0, t, 0), (0, 0, (1, 0), 1), (0, 0, (2, 0), 2),
                                   (0, 1, t, 0), (1, 1, t, 1), (1, 2, t, 0), (2, 2, t, 2)))
    batch = next(b for b in lasso_words(2, 4) if b.prefix_len == 0 and b.cycle_len == 2)
    expected = truth(parse("GFa & GFb"), batch, ("a", "b"))
    assert tgba_accepts(g, batch).tolist() == expected.tolist()
    none = TGBA(("a", "b"), 1, 0, 0, ((0, 0, (1, 0), 0),))  # no set: every run accepts
    assert tgba_accepts(none, batch).tolist() == [all(x & 1 for x in batch.word(w)[1])
                                                  for w in range(batch.size)]


def test_counterexample_finds_a_missing_run() -> None:
    b = translate("F a")
    crippled = Buchi(b.props, b.n_states, b.init, b.accepting,
                     tuple(e for e in b.edges if e.src != e.dst or e.src in b.accepting))
    found = counterexample("F a", crippled, bound=3)
    assert found is not None and found.expected and found.prefix == ((),)


# ------------------------------------------------------------------ checker


def test_a_planted_bug_is_reported_at_its_step(monkeypatch) -> None:
    real = translation_module.reduce_buchi

    def drop_an_accepting_loop(b: Buchi) -> Buchi:
        b = real(b)
        loops = [e for e in b.edges if e.src == e.dst and e.src in b.accepting]
        return Buchi(b.props, b.n_states, b.init, b.accepting,
                     tuple(e for e in b.edges if e != loops[0]))

    monkeypatch.setattr(translation_module, "reduce_buchi", drop_an_accepting_loop)
    translation_module._translate.cache_clear()
    report = check("GF a & G(a -> X b)", bound=3)
    translation_module._translate.cache_clear()
    assert not report.ok
    assert report.disagreements[0].stage == "reduced-0"
    assert {d.stage for d in report.disagreements} >= {"reduced-0", "translate"}
    assert "rejects a word of the language" in str(report.disagreements[0])


def test_report_of_a_correct_translation() -> None:
    report = check("a U (b & X c)")
    assert report.ok and report.bound == 4 and report.words == count_words(3, 4)


def test_families() -> None:
    assert len(DWYER) == 11 and all(len(v) == len(SCOPES) for v in DWYER.values())
    assert len(dwyer()) == 55 and len(etessami_holzmann()) == 12 and len(somenzi_bloem()) == 27
    rng = random.Random(0)
    made = instances([f for _, f in dwyer()], rng, 50, "ab")
    assert all(set(atomic_propositions(f)) <= {"a", "b"} for f in made)
    sizes = [random_formula(rng, n, "abc") for n in range(1, 13)]
    assert len(set(sizes)) == 12
    formulas_ = sweep_formulas(300, seed=1)
    assert len(formulas_) == 300 and len({f for _, f in formulas_}) == 300
    assert formulas_[:94] == [(n, f) for n, f in pattern_formulas()]


# ------------------------------------------------------------- the CI sweep


def ci_bound(f: Formula) -> int:
    """The CI bound: |prefix| + |cycle| <= 3 up to 4 propositions, 2 for 5-6, 1 beyond."""
    n = len(atomic_propositions(f))
    return 3 if n <= 4 else 2 if n <= 6 else 1


def assert_ok(f: Formula, bound: int) -> None:
    report = check(f, bound)
    assert report.ok, [str(d) for d in report.disagreements]


@pytest.mark.parametrize(("name", "f"), pattern_formulas(), ids=lambda x: str(x))
def test_patterns(name: str, f: Formula) -> None:
    assert_ok(f, ci_bound(f))


@pytest.mark.parametrize("seed", range(4))
def test_pattern_instances(seed: int) -> None:
    rng = random.Random(seed)
    templates = [f for _, f in pattern_formulas()]
    for f in instances(templates, rng, 40, "abc"):
        assert_ok(f, 3)


@pytest.mark.parametrize("size", range(1, 13))
def test_random_formulas_of_growing_size(size: int) -> None:
    rng = random.Random(size)
    for _ in range(20):
        assert_ok(random_formula(rng, size, "abc"), 3)


@pytest.mark.parametrize("text", shared_formulas())
def test_shared_formulas(text: str) -> None:
    f = parse(text)
    assert_ok(f, max_length_for(len(atomic_propositions(f)), 600))


@pytest.mark.slow
def test_release_sweep() -> None:
    """20 000 formulas at the release bounds (see planner.verify.differential.default_bound);
    also ``python -m planner.verify``."""
    result = run(sweep_formulas(20_000), jobs=os.cpu_count() or 1)
    assert result.formulas == 20_000
    assert not result.failures, [(fam, r.formula, [str(d) for d in r.disagreements])
                                 for fam, r in result.failures[:10]]
