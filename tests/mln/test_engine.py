"""The engine against brute force: every world of tiny MLNs enumerated, and weights recovered from sampled data."""

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from deskorg.mln.ground import Compiled, ground
from deskorg.mln.infer import by_predicate, gibbs_marginals, map_state, marginals
from deskorg.mln.learn import EXACT, PLL, fit_stacked, learn, log_likelihood, stack
from deskorg.mln.parse import (
    And,
    Atom,
    Equal,
    Evidence,
    Implies,
    Not,
    Or,
    Var,
    parse_db,
    parse_mln,
    read_db,
    read_mln,
)

DATA = Path(__file__).parent / "data" / "mln"

MINI_DESK = """
color = {Red, Blue}
quad = {1, 2}
dir = {E, W, N}
color(obj, color)
quad(obj, quad!)
dir(obj, obj, dir!)
0 color(?o,+?c) ^ quad(?o,+?q)
0 color(?o1,+?c1) ^ color(?o2,+?c2) ^ dir(?o1,?o2,+?d)
quad(?o, 2) => !color(?o, Blue).
"""


# ------------------------------------------------------------------------------------------ brute force
def _eval(node, world, binding):
    if isinstance(node, Atom):
        args = tuple(binding[a.name] if isinstance(a, Var) else a.value for a in node.args)
        return world.get((node.pred, args), False)
    if isinstance(node, Equal):
        l, r = (binding[t.name] if isinstance(t, Var) else t.value for t in (node.left, node.right))
        return (l != r) if node.negated else (l == r)
    if isinstance(node, Not):
        return not _eval(node.child, world, binding)
    if isinstance(node, And):
        return all(_eval(c, world, binding) for c in node.children)
    if isinstance(node, Or):
        return any(_eval(c, world, binding) for c in node.children)
    if isinstance(node, Implies):
        return (not _eval(node.left, world, binding)) or _eval(node.right, world, binding)
    return _eval(node.left, world, binding) == _eval(node.right, world, binding)


class Brute:
    """Every world of the query atoms (one value per functional block), scored by plain Python loops."""

    def __init__(self, compiled: Compiled, db: Evidence, weights):
        mln = compiled.mln
        doms = {t: list(v) for t, v in mln.domains.items()}  # the world: the MLN's constants, +? values, the db's
        for t in compiled.templates:
            for _, typ, vals in t.plus_vars:
                doms[typ] += [v for v in vals if v not in doms[typ]]
        for t, cs in db.domains.items():
            doms.setdefault(t, [])
            doms[t] += [c for c in cs if c not in doms[t]]
        self.blocks = []  # (pred, fixed args positions..., list of atoms one of which is true / or binary)
        for name in compiled.query:
            p = mln.predicates[name]
            if p.functional is None:
                for args in itertools.product(*(doms[t] for t in p.types)):
                    self.blocks.append([None, (name, args)])  # binary: None = false
            else:
                rest = [t for i, t in enumerate(p.types) if i != p.functional]
                for r in itertools.product(*(doms[t] for t in rest)):
                    opts = []
                    for v in doms[p.types[p.functional]]:
                        args = list(r)
                        args.insert(p.functional, v)
                        opts.append((name, tuple(args)))
                    self.blocks.append(opts)
        evidence = {k: v for k, v in db.atoms.items() if k[0] not in compiled.query}
        self.worlds, self.scores = [], []
        for choice in itertools.product(*self.blocks):
            world = dict(evidence)
            for atom in choice:
                if atom is not None:
                    world[atom] = True
            score, ok = 0.0, True
            for f in range(compiled.n_formulas):
                t, subst = compiled.expansion(f)
                names = [n for n, _ in t.reg_vars]
                for vals in itertools.product(*(doms[typ] for _, typ in t.reg_vars)):
                    b = dict(zip(names, vals), **subst)
                    truth = _eval(t.formula.node, world, b)
                    if t.formula.hard and not truth:
                        ok = False
                    elif not t.formula.hard:
                        score += weights[f] * truth
            if ok:
                self.worlds.append(world)
                self.scores.append(score)
        s = np.array(self.scores)
        self.logz = float(np.log(np.exp(s - s.max()).sum()) + s.max())
        self.p = np.exp(s - self.logz)

    def prob(self, atom) -> float:
        return float(sum(p for p, w in zip(self.p, self.worlds) if w.get(atom, False)))

    def log_prob(self, world_atoms) -> float:
        for w, s in zip(self.worlds, self.scores):
            if all(w.get(a, False) == v for a, v in world_atoms.items()):
                return s - self.logz
        return -math.inf

    def map_world(self):
        return self.worlds[int(np.argmax(self.scores))]


def _engine_marginal(net, probs, atom, compiled):
    name, args = atom
    p = compiled.mln.predicates[name]
    q = net.preds[name]
    per = by_predicate(net, probs)[name]
    idx = [net.domains[t].index(a) for t, a in zip(p.types, args)]
    if q.functional:
        v = idx.pop(p.functional)
        return float(per[tuple(idx)][v])
    return float(per[tuple(idx)][1])


def _assert_marginals(net, probs, brute, compiled, tol: float):
    """Every query atom's marginal in ``probs`` is the enumerated one, within ``tol``."""
    for atom in _all_query_atoms(brute):
        assert _engine_marginal(net, probs, atom, compiled) == pytest.approx(brute.prob(atom), abs=tol), atom


def _assert_map(net, state, brute, compiled):
    """The engine's MAP state, as a world, is as probable as the best enumerated world (ties allowed)."""
    world = {}
    for atom in _all_query_atoms(brute):
        world[atom] = _engine_marginal(net, np.eye(net.vmax)[state], atom, compiled) == 1.0
    assert brute.log_prob(world) == pytest.approx(max(brute.scores) - brute.logz, abs=1e-9)


def _all_query_atoms(brute):
    for blk in brute.blocks:
        for a in blk:
            if a is not None:
                yield a


def _rand_weights(compiled, seed):
    return np.where(compiled.hard, 0.0, np.random.default_rng(seed).normal(0, 1.2, compiled.n_formulas))


# ------------------------------------------------------------------------------------------ exact cases
def test_mini_desk_marginals_and_likelihood_are_exact():
    mln = parse_mln(MINI_DESK, "mini.mln")
    db = parse_db("color(O1, Red)\ncolor(O2, Blue)\nquad(O1, 2)\nquad(O2, 1)\n"
                  "dir(O1, O2, W)\ndir(O2, O1, E)\ndir(O1, O1, N)\ndir(O2, O2, N)\n", mln, "d.db")[0]
    compiled = Compiled(mln, ["quad", "dir"], [db])
    w = _rand_weights(compiled, 1)
    net = ground(compiled, db)
    assert net.decomposable
    brute = Brute(compiled, db, w)
    probs = marginals(net, w)
    _assert_marginals(net, probs, brute, compiled, tol=1e-10)
    # the hard formula forbids quad(O2, 2) for the blue object
    assert _engine_marginal(net, probs, ("quad", ("O2", "2")), compiled) == 0.0
    # conditional log-likelihood of the observed world, and its gradient by finite differences
    observed = {k: v for k, v in db.atoms.items() if k[0] in ("quad", "dir")}
    data = stack([net])
    ll, grad = log_likelihood(data, w)
    assert ll == pytest.approx(brute.log_prob(observed), abs=1e-9)
    eps = 1e-6
    for f in np.flatnonzero(~compiled.hard)[::3]:
        d = np.zeros_like(w)
        d[f] = eps
        num = (log_likelihood(data, w + d)[0] - log_likelihood(data, w - d)[0]) / (2 * eps)
        assert grad[f] == pytest.approx(num, abs=1e-5)
    # MAP by ILP is the most probable world
    _assert_map(net, map_state(net, w), brute, compiled)


def test_objects_example_exact_against_enumeration():
    mln = read_mln(DATA / "objects.mln")
    dbs = read_db(DATA / "objects.db", mln)
    compiled = Compiled(mln, ["is_a"], dbs)
    w = _rand_weights(compiled, 2)
    for db in dbs:
        net = ground(compiled, db)
        brute = Brute(compiled, db, w)
        probs = marginals(net, w)
        _assert_marginals(net, probs, brute, compiled, tol=1e-10)


# ------------------------------------------------------------------------------------------ coupled cases
@pytest.mark.slow
def test_smokers_map_and_gibbs_against_enumeration():
    mln = read_mln(DATA / "smokers.mln")
    db = parse_db("Friends(Anna, Bob)\nFriends(Bob, Chris)\nFriends(Chris, Chris)\n", mln)[0]
    compiled = Compiled(mln, ["Smokes", "Cancer"], [db])
    w = compiled.init_weights
    net = ground(compiled, db)
    assert not net.decomposable
    brute = Brute(compiled, db, w)
    probs = gibbs_marginals(net, w, n_sweeps=3000, burn_in=200, random_state=0)
    _assert_marginals(net, probs, brute, compiled, tol=0.03)
    again = gibbs_marginals(net, w, n_sweeps=3000, burn_in=200, random_state=0)
    assert np.array_equal(probs, again)  # seeded
    _assert_map(net, map_state(net, w), brute, compiled)


def test_hard_formula_coupling_blocks():
    mln = parse_mln("""
animal = {Tweety, Pingu, Opus}
bird(animal)
penguin(animal)
flies(animal)
2.0 bird(?a) => flies(?a)
-0.5 bird(?a)
flies(?a) => bird(?a).
penguin(?a) => !flies(?a).
""")
    db = parse_db("penguin(Pingu)\n", mln)[0]
    compiled = Compiled(mln, ["bird", "flies"], [db])
    w = compiled.init_weights
    net = ground(compiled, db)
    assert not net.decomposable
    brute = Brute(compiled, db, w)
    probs = gibbs_marginals(net, w, n_sweeps=4000, random_state=1)
    _assert_marginals(net, probs, brute, compiled, tol=0.03)
    assert _engine_marginal(net, probs, ("flies", ("Pingu",)), compiled) == 0.0
    _assert_map(net, map_state(net, w), brute, compiled)


def test_coupled_learning_falls_back_to_pseudo_likelihood_and_says_so():
    mln = read_mln(DATA / "smokers.mln")
    dbs = read_db(DATA / "smokers.db", mln)
    _, res = learn(mln, dbs, ["Smokes", "Cancer"], sigma=2.0)
    assert res.method == PLL and not res.exact
    assert np.isfinite(res.weights).all()
    mln2 = read_mln(DATA / "objects.mln")
    _, res2 = learn(mln2, read_db(DATA / "objects.db", mln2), ["is_a"])
    assert res2.method == EXACT


def test_pseudo_likelihood_matches_its_definition():
    mln = read_mln(DATA / "smokers.mln")
    db = read_db(DATA / "smokers.db", mln)[0]
    compiled = Compiled(mln, ["Smokes", "Cancer"], [db])
    w = np.array([0.7, -0.4])
    data = stack([ground(compiled, db)])
    pll, _ = log_likelihood(data, w)
    # by hand: sum over query atoms of log P(atom = observed | all other atoms observed)
    brute = Brute(compiled, db, w)
    observed = {a: db.atoms.get(a, False) for a in _all_query_atoms(brute)}
    want = 0.0
    for a in observed:
        flipped = dict(observed)
        flipped[a] = not observed[a]
        lp, lq = brute.log_prob(observed), brute.log_prob(flipped)
        want += lp - np.logaddexp(lp, lq)
    assert pll == pytest.approx(want, abs=1e-9)


def test_evidence_violating_a_hard_formula_is_reported():
    mln = read_mln(DATA / "tweety.mln")
    db = parse_db("penguin(Pingu)\n", mln, "bad.db")[0]  # bird is evidence here and Pingu is no bird
    with pytest.raises(ValueError, match=r"bad.db#1: the evidence violates hard formula penguin\(\?a\) => bird\(\?a\)"
                                         r" \(line 8\) for \?a=Pingu"):
        ground(Compiled(mln, ["flies"], [db]), db)


# ------------------------------------------------------------------------------------------ learning
def _sample_desk(n_scenes, k, w_quad, w_dir, rng):
    colors, quads, dirs = ["Red", "Blue", "Green"], ["1", "2", "3", "4"], ["E", "W", "N"]
    mln = parse_mln(f"""
color = {{{', '.join(colors)}}}
quad = {{{', '.join(quads)}}}
dir = {{{', '.join(dirs)}}}
color(obj, color)
quad(obj, quad!)
dir(obj, obj, dir!)
0 color(?o,+?c) ^ quad(?o,+?q)
0 color(?o1,+?c1) ^ color(?o2,+?c2) ^ dir(?o1,?o2,+?d)
""")
    dbs = []
    for s in range(n_scenes):
        db = Evidence(name=f"s{s}")
        c = rng.integers(0, 3, k)
        for i in range(k):
            db.add(mln.predicates["color"], (f"o{i}", colors[c[i]]))
            p = np.exp(w_quad[c[i]]) / np.exp(w_quad[c[i]]).sum()
            db.add(mln.predicates["quad"], (f"o{i}", quads[rng.choice(4, p=p)]))
        for i in range(k):
            for j in range(k):
                if i != j:
                    p = np.exp(w_dir[c[i], c[j]]) / np.exp(w_dir[c[i], c[j]]).sum()
                    db.add(mln.predicates["dir"], (f"o{i}", f"o{j}", dirs[rng.choice(3, p=p)]))
        dbs.append(db)
    return mln, dbs


def test_learning_recovers_known_weights():
    rng = np.random.default_rng(7)
    w_quad = rng.normal(0, 1, (3, 4))
    w_quad -= w_quad.mean(1, keepdims=True)  # the identifiable (zero-sum) representative
    w_dir = rng.normal(0, 1, (3, 3, 3))
    w_dir -= w_dir.mean(2, keepdims=True)
    mln, dbs = _sample_desk(400, 4, w_quad, w_dir, rng)
    compiled, res = learn(mln, dbs, ["quad", "dir"], sigma=20.0)
    assert res.exact and res.converged
    want = np.concatenate([w_quad.ravel(), w_dir.ravel()])  # +? expansion order: row-major over the +? variables
    assert np.abs(res.weights - want).max() < 0.35
    assert np.corrcoef(res.weights, want)[0, 1] > 0.98
    # the prior centres every group of formulas that differ only in the query value
    got = res.weights[:12].reshape(3, 4)
    assert np.abs(got.sum(1)).max() < 1e-3


def test_collapsed_blocks_give_the_uncollapsed_likelihood_and_weights():
    # identical observed blocks are kept once with a count (Stacker): the likelihood, its gradient and
    # the learned weights must be those of stacking every block of every database
    rng = np.random.default_rng(11)
    w_quad, w_dir = rng.normal(0, 1, (3, 4)), rng.normal(0, 1, (3, 3, 3))
    mln, dbs = _sample_desk(80, 4, w_quad, w_dir, rng)
    compiled = Compiled(mln, ["quad", "dir"], dbs)
    nets = [ground(compiled, db) for db in dbs]
    full, small = stack(nets, collapse=False), stack(nets)
    assert full.n_blocks == small.n_blocks == 80 * (4 + 12)
    assert len(small.counts) == 3 + 9  # a quadrant block per colour, a relation block per pair of colours
    for seed in range(3):
        w = _rand_weights(compiled, seed)
        (ll_f, g_f), (ll_s, g_s) = log_likelihood(full, w), log_likelihood(small, w)
        assert ll_s == pytest.approx(ll_f, rel=1e-12)
        assert np.allclose(g_s, g_f, rtol=1e-12, atol=1e-9)
    want = fit_stacked(compiled, full, 1.0, tol=1e-10)
    _, got = learn(mln, dbs, ["quad", "dir"], sigma=1.0, tol=1e-10)
    assert got.converged and got.n_blocks == want.n_blocks
    assert np.abs(got.weights - want.weights).max() < 1e-7
    assert got.objective == pytest.approx(want.objective, rel=1e-12)
    # coupled networks (pseudo-likelihood): blocks conditioned on their neighbours collapse the same way
    smokers = read_mln(DATA / "smokers.mln")
    sdbs = read_db(DATA / "smokers.db", smokers)
    sc = Compiled(smokers, ["Smokes", "Cancer"], sdbs)
    snets = [ground(sc, db) for db in sdbs]
    w = np.array([0.7, -0.4])
    assert log_likelihood(stack(snets), w)[0] == pytest.approx(log_likelihood(stack(snets, collapse=False), w)[0],
                                                             rel=1e-12)


def test_no_overflow_with_huge_weights():
    mln = parse_mln(MINI_DESK)
    db = parse_db("color(O1, Red)\ncolor(O2, Blue)\nquad(O1, 1)\nquad(O2, 1)\ndir(O1, O2, W)\ndir(O2, O1, E)\n",
                  mln)[0]
    compiled = Compiled(mln, ["quad", "dir"], [db])
    net = ground(compiled, db)
    with np.errstate(over="raise", invalid="raise", divide="raise", under="ignore"):
        for scale in (1e3, 1e6, 1e12):
            w = np.where(compiled.hard, 0, np.linspace(-scale, scale, compiled.n_formulas))
            ll, g = log_likelihood(stack([net]), w)
            p = marginals(net, w)
            assert np.isfinite(ll) and np.isfinite(g).all()
            assert np.isfinite(p).all()
            assert np.allclose(np.where(net.allowed, p, 0).sum(1), 1.0)


def test_equality_constraints_against_enumeration():
    mln = parse_mln("""
shape = {Round, Long}
class = {Cup, Spoon}
shape(obj, shape)
is_a(obj, class!)
0 shape(?o, +?s) ^ is_a(?o, +?c) ^ ?o =/= O1
0.8 is_a(?a, Cup) ^ is_a(?b, Cup) ^ ?a = ?b
-0.3 is_a(?o, Spoon) ^ !(?o = O2)
""")
    db = parse_db("shape(O1, Round)\nshape(O2, Long)\nshape(O3, Round)\n", mln)[0]
    compiled = Compiled(mln, ["is_a"], [db])
    w = _rand_weights(compiled, 3)
    w[-2:] = [0.8, -0.3]
    net = ground(compiled, db)
    assert net.decomposable  # ?a = ?b keeps the second formula on one block
    brute = Brute(compiled, db, w)
    probs = marginals(net, w)
    _assert_marginals(net, probs, brute, compiled, tol=1e-10)


def test_every_public_callable_of_the_engine_says_what_it_promises():
    import ast

    missing = []
    for path in sorted((Path(__file__).resolve().parents[2] / "src" / "deskorg" / "mln").glob("*.py")):
        def visit(body, prefix=""):
            for n in body:
                if isinstance(n, (ast.FunctionDef, ast.ClassDef)) and not n.name.startswith("_"):
                    if not ast.get_docstring(n):
                        missing.append(f"{path.name}:{n.lineno} {prefix}{n.name}")
                    if isinstance(n, ast.ClassDef):
                        visit(n.body, n.name + ".")
        visit(ast.parse(path.read_text(encoding="utf-8")).body)
    assert not missing, missing
