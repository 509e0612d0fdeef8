"""judge_batch: every trace judged by its own monitor in one walk, as one by one."""

from __future__ import annotations

import numpy as np
import pytest

from planner.automata import from_hoa, to_hoa, translate
from planner.planning.conjunctions import ConjunctionMonitor, monitor_for
from planner.planning.monitor import (
    SATISFIED,
    UNDECIDED,
    VIOLATED,
    Judgement,
    Monitor,
    judge_batch,
)

PROPS = tuple("abcdefgh")
FORMULAS = ["F a", "G !a", "a U b", "G(a -> F b)", "X a", "FG a", "GF a & GF b", "!a U b",
            "GF a & GF b & GF c",
            "F(a & F(b & F c))", "F(a & X(!b U c)) & G !d", "true", "false", "a W b",
            "F(a & F b) & F(c & F d) & F(e & F(f & F g))", "(!a U b) & (!c U d)"]


def reference(monitor: Monitor, traces: np.ndarray) -> Judgement:
    """The trace walk of one monitor as it was before judge_batch (the oracle); the
    accepting visits of a formula with automata of several orders are the most over
    those automata."""
    weights = 1 << np.arange(traces.shape[-1])
    letters = (traces.astype(np.int64) * weights).sum(-1)
    uniq, inv = np.unique(letters, return_inverse=True)
    inv = inv.reshape(letters.shape)
    n, t_len = inv.shape
    phi, not_phi = monitor._phi, monitor._not_phi
    mats, sets = phi.matrices(uniq), phi.start(n)
    if not_phi is not None:
        not_mats, not_sets = not_phi.matrices(uniq), not_phi.start(n)
    verdict, step = np.zeros(n, np.int8), np.full(n, -1, np.int64)
    counters = monitor._order_runners or (phi,)
    count_mats = [c.matrices(uniq) for c in counters]
    best = [np.where(c.start(n), 0, -1).astype(np.int64) for c in counters]
    stretch = np.full(n, -1, np.int64)

    def decide(t):
        new = (verdict == UNDECIDED) & ~sets.any(1)
        verdict[new], step[new] = VIOLATED, t
        done = ~not_sets.any(1) if not_phi is not None else (sets & phi.universal).any(1)
        new = (verdict == UNDECIDED) & done
        verdict[new], step[new] = SATISFIED, t

    decide(0)
    for t in range(t_len):
        m = mats[inv[:, t]]
        sets = (sets[:, :, None] & m).any(1)
        if (verdict == UNDECIDED).any():
            if not_phi is not None:
                not_sets = (not_sets[:, :, None] & not_mats[inv[:, t]]).any(1)
            decide(t)
        accepting = (sets & phi.accepting).any(1)
        stretch = np.where(accepting, np.where(stretch < 0, t, stretch), -1)
        for k, c in enumerate(counters):
            b = np.where(count_mats[k][inv[:, t]], best[k][:, :, None], -1).max(1)
            best[k] = np.where(b >= 0, b + c.accepting, -1)
    satisfied = verdict == SATISFIED
    ends = (verdict != VIOLATED) & (stretch >= 0)
    return Judgement(verdict, step, satisfied | ends,
                     np.where(satisfied, step, np.where(ends, stretch, -1)),
                     np.maximum(np.max([b.max(1, initial=-1) for b in best], axis=0), 0))


def expected(monitor, traces):
    parts = [reference(m, traces) for m in monitor.runs()]
    return monitor.combine(parts)


def random_traces(rng, n, t, exclusive):
    if exclusive:  # at most one proposition at a time, mostly empty letters
        which = rng.integers(-6, len(PROPS), size=(n, t))
        return (which[..., None] == np.arange(len(PROPS))).astype(bool)
    return rng.random((n, t, len(PROPS))) < 0.15


@pytest.mark.parametrize("exclusive", [True, False])
def test_a_mixed_batch_is_judged_as_each_monitor_alone(exclusive):
    rng = np.random.default_rng(0)
    monitors = [monitor_for(f, PROPS) for f in FORMULAS]
    monitors.append(Monitor(from_hoa(to_hoa(translate("F(a & F b)", PROPS)))))  # no ¬φ
    assert any(isinstance(m, ConjunctionMonitor) for m in monitors)
    pick = rng.integers(len(monitors), size=300)
    traces = random_traces(rng, 300, 40, exclusive)
    got = judge_batch([monitors[i] for i in pick], traces)
    for k, m in enumerate(monitors):
        idx = np.flatnonzero(pick == k)
        want = expected(m, traces[idx])
        for name, a, b in zip(Judgement._fields, got, want, strict=True):
            assert a.dtype == b.dtype, name
            np.testing.assert_array_equal(a[idx], b, err_msg=f"{FORMULAS[k:k + 1]} {name}")
        # the verdicts vary, so the test can tell the monitors apart
    assert len(set(got.verdict.tolist())) == 3 and got.success.any() and not got.success.all()


def test_monitor_judge_keeps_its_batch_shape_and_checks_the_columns():
    m = Monitor("F(a & F b)", PROPS)
    one = np.zeros((5, len(PROPS)), bool)
    one[1, 0] = one[3, 1] = True
    j = m.judge(one)
    assert j.verdict.shape == () and int(j.verdict) == SATISFIED and int(j.success_step) == 3
    assert judge_batch([], np.zeros((0, 5, len(PROPS)), bool)).verdict.shape == (0,)
    with pytest.raises(ValueError, match="traces must be"):
        m.judge(np.zeros((5, 3), bool))
    with pytest.raises(ValueError, match="same propositions"):
        judge_batch([m, Monitor("F a", ("a",))], np.zeros((2, 5, len(PROPS)), bool))


def test_walking_in_chunks_changes_nothing(monkeypatch):
    from planner.planning import monitor as monitor_mod

    rng = np.random.default_rng(1)
    monitors = [monitor_for(f, PROPS) for f in FORMULAS]
    pick = rng.integers(len(monitors), size=120)
    traces = random_traces(rng, 120, 30, True)
    whole = judge_batch([monitors[i] for i in pick], traces)
    monkeypatch.setattr(monitor_mod, "WALK_CHUNK", 7)
    chunked = judge_batch([monitors[i] for i in pick], traces)
    for a, b in zip(whole, chunked, strict=True):
        np.testing.assert_array_equal(a, b)
