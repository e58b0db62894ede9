"""fit_rbf_svm: grouped inner folds, the grid choice, the reduced state and its exactness."""

import platform

import numpy as np
import pytest
from sklearn.metrics import f1_score
from sklearn.metrics.pairwise import euclidean_distances
from sklearn.model_selection import GroupKFold
from sklearn.svm import SVC

from cttm.exceptions import ConfigError, DataError
from cttm.models.svm import PAPER_GRID, SMALL_GRID, RBFSVMState, fit_rbf_svm, grid_values

GRID = ((-3, 1, 5), (-5, -1))


def _rows(seed=0, n=60, groups=6, d=3, shift=2.5):
    rng = np.random.default_rng(seed)
    y = np.array([0, 1] * (n // 2))
    X = rng.normal(size=(n, d))
    X[:, 0] += shift * y
    return X, y, np.repeat(np.arange(groups), n // groups)


def _standardised(X):
    scale = X.std(axis=0)
    scale[scale == 0] = 1.0
    return (X - X.mean(axis=0)) / scale


def test_named_grids():
    c, g = grid_values("small")
    np.testing.assert_array_equal(c, 2.0 ** np.array(SMALL_GRID[0]))
    np.testing.assert_array_equal(g, 2.0 ** np.array(SMALL_GRID[1]))
    # the small grid's γ is relative to the descriptor size; explicit exponents are not
    _, g500 = grid_values("small", 500)
    np.testing.assert_allclose(g500, 2.0 ** np.array(SMALL_GRID[1]) / 500)
    _, g_explicit = grid_values(((0,), (-3,)), 500)
    np.testing.assert_array_equal(g_explicit, [2.0 ** -3])
    c, g = grid_values("paper")
    assert (c.size, g.size) == (11, 10) and (c[0], c[-1]) == (2.0 ** -5, 2.0 ** 15)
    assert (g[0], g[-1]) == (2.0 ** -15, 2.0 ** 3) and PAPER_GRID[1][-1] == 3


def test_inner_folds_are_grouped_with_groups_and_stratified_without():
    X, y, g = _rows()
    assert fit_rbf_svm(X, y, g, grid=GRID, inner_folds=3)[1]["cv"] == "GroupKFold(3)"
    # Fewer subjects than folds: one fold per subject.
    two = np.repeat([0, 1], 30)
    assert fit_rbf_svm(X, y, two, grid=GRID, inner_folds=3)[1]["cv"] == "GroupKFold(2)"
    assert fit_rbf_svm(X, y, None, grid=GRID, inner_folds=3)[1]["cv"] == "StratifiedKFold(3)"
    one = np.zeros(len(y), dtype=int)
    assert fit_rbf_svm(X, y, one, grid=GRID, inner_folds=3)[1]["cv"] == "StratifiedKFold(3)"


def test_grid_scores_are_grouped_f1_of_the_give_class():
    X, y, g = _rows(seed=1)
    _, search = fit_rbf_svm(X, y, g, grid=GRID, inner_folds=3)
    Z = _standardised(X)  # standardised once on all rows, as fit_rbf_svm does
    for gi, gamma in enumerate(search["gamma_values"]):
        for ci, C in enumerate(search["c_values"]):
            f1 = []
            for tr, te in GroupKFold(3).split(Z, y, g):
                pred = SVC(C=C, gamma=gamma).fit(Z[tr], y[tr]).predict(Z[te])
                f1.append(f1_score(y[te], pred, zero_division=0))
            assert search["grid_f1"][gi][ci] == pytest.approx(np.mean(f1), abs=1e-12)


def test_chosen_point_is_on_the_grid_and_has_the_best_mean_f1():
    X, y, g = _rows(seed=2, shift=1.0)
    state, search = fit_rbf_svm(X, y, g, grid=GRID, inner_folds=3)
    assert search["c_values"] == [2.0 ** c for c in GRID[0]]
    assert search["gamma_values"] == [2.0 ** e for e in GRID[1]]
    scores = np.array(search["grid_f1"])
    assert scores.shape == (2, 3)  # (γ, C)
    assert search["C"] in search["c_values"] and search["gamma"] in search["gamma_values"]
    gi, ci = search["gamma_values"].index(search["gamma"]), search["c_values"].index(search["C"])
    assert search["f1_give_cv"] == scores[gi, ci] == scores.max()
    # Ties go to the smaller C, then the smaller γ.
    best = [(search["c_values"][c], search["gamma_values"][gm])
            for gm in range(scores.shape[0]) for c in range(scores.shape[1])
            if scores[gm, c] == scores.max()]
    assert (search["C"], search["gamma"]) == min(best)
    assert (state.C, state.gamma) == (search["C"], search["gamma"])


def test_ties_go_to_the_smallest_c_then_gamma():
    # Perfectly separable: every grid point scores F1 = 1, so the first corner wins.
    X, y, g = _rows(seed=3, shift=20.0)
    _, search = fit_rbf_svm(X, y, g, grid=GRID, inner_folds=3)
    assert np.all(np.array(search["grid_f1"]) == 1.0)
    assert (search["C"], search["gamma"]) == (2.0 ** -3, 2.0 ** -5)


def test_decision_function_equals_sklearn_svc_on_standardised_rows():
    X, y, g = _rows(seed=4, d=5, shift=1.5)
    X[:, 4] = 7.0  # a constant column: its scale is taken as 1
    state, search = fit_rbf_svm(X, y, g, grid=GRID, inner_folds=3)
    Z = _standardised(X)
    ref = SVC(C=search["C"], gamma=search["gamma"]).fit(Z, y)
    Xt = np.random.default_rng(5).normal(size=(25, 5))
    Xt[:, 4] = 7.0
    np.testing.assert_allclose(state.decision_function(Xt),
                               ref.decision_function(_standardised_like(Xt, X)),
                               rtol=0, atol=1e-9)
    np.testing.assert_array_equal(state.predict(Xt),
                                  (state.decision_function(Xt) > 0).astype(int))
    p = state.predict_proba(Xt)
    np.testing.assert_allclose(p.sum(axis=1), 1.0)
    assert state.platt_a > 0  # a higher margin means a likelier give


def _standardised_like(Xt, X):
    scale = X.std(axis=0)
    scale[scale == 0] = 1.0
    return (Xt - X.mean(axis=0)) / scale


def test_arrays_round_trip_predicts_identically():
    X, y, g = _rows(seed=6)
    state, _ = fit_rbf_svm(X, y, g, grid=GRID, inner_folds=3)
    arrays = {k: np.array(v, copy=True) for k, v in state.to_arrays().items()}
    assert all(isinstance(v, np.ndarray) for v in arrays.values())
    back = RBFSVMState.from_arrays(arrays)
    Xt = np.random.default_rng(7).normal(size=(30, 3))
    np.testing.assert_array_equal(back.decision_function(Xt), state.decision_function(Xt))
    np.testing.assert_array_equal(back.predict_proba(Xt), state.predict_proba(Xt))
    np.testing.assert_array_equal(back.predict(Xt), state.predict(Xt))


def test_one_row_scores_bit_identically_alone_and_in_a_batch():
    X, y, g = _rows(seed=8, d=40)
    state, _ = fit_rbf_svm(X, y, g, grid=GRID, inner_folds=3)
    Xt = np.random.default_rng(9).normal(size=(17, 40))
    batch = state.decision_function(Xt)
    alone = np.array([state.decision_function(Xt[i:i + 1])[0] for i in range(len(Xt))])
    np.testing.assert_array_equal(alone, batch)
    np.testing.assert_array_equal(state.decision_function(Xt[::-1])[::-1], batch)


def test_decision_sums_in_the_documented_order():
    # Σ_s coef_s · exp(−γ Σ_j (z_j − sv_sj)²), each sum taken in index order (as every
    # released model scored): a reference with Python's sequential sums and libm's exp.
    import math

    X, y, g = _rows(seed=10, d=7)
    state, _ = fit_rbf_svm(X, y, g, grid=GRID, inner_folds=3)
    Xt = np.random.default_rng(11).normal(size=(6, 7))
    Z = (Xt - state.mean) / state.scale
    expected = []
    for z in Z:
        total = 0.0
        for coef, sv in zip(state.dual_coef, state.support_vectors, strict=True):
            d2 = 0.0
            for a, b in zip(z, sv, strict=True):
                d2 += (a - b) * (a - b)
            total += coef * math.exp(-state.gamma * d2)
        expected.append(total + state.intercept)
    np.testing.assert_array_equal(state.decision_function(Xt), expected)


def test_same_seed_same_result():
    X, y, _ = _rows(seed=10, shift=1.0)
    a, sa = fit_rbf_svm(X, y, None, grid=GRID, inner_folds=3, random_state=4)
    b, sb = fit_rbf_svm(X, y, None, grid=GRID, inner_folds=3, random_state=4)
    for key in ("oof_decision", "oof_tested"):
        np.testing.assert_array_equal(sa.pop(key), sb.pop(key))
    assert sa == sb
    for key, value in a.to_arrays().items():
        np.testing.assert_array_equal(value, b.to_arrays()[key])


def test_clear_errors():
    X, y, g = _rows()
    with pytest.raises(DataError, match="both classes"):
        fit_rbf_svm(X, np.zeros(len(y), int), g, grid=GRID)
    with pytest.raises(DataError, match="one label per row"):
        fit_rbf_svm(X, y[:-1], g, grid=GRID)
    with pytest.raises(DataError, match="one label per row"):
        fit_rbf_svm(X[:, 0], y, g, grid=GRID)
    with pytest.raises(ConfigError, match=r"'grid' parameter must be 'small', 'paper' or "
                                          r"\(C exponents, gamma exponents\)\. Got 'huge'"):
        fit_rbf_svm(X, y, g, grid="huge")
    for grid in (((1, 2), (3,), (4,)), 7, ((), (1,)), (("a",), (1,)), ((1.0, float("nan")),
                                                                        (0,))):
        with pytest.raises(ConfigError, match="'grid' parameter"):
            fit_rbf_svm(X, y, g, grid=grid)
    with pytest.raises(ConfigError, match="class_weight"):
        fit_rbf_svm(X, y, g, grid=GRID, class_weight="heavy")
    state, _ = fit_rbf_svm(X, y, g, grid=GRID, inner_folds=3)
    with pytest.raises(DataError, match="Descriptors must have 3 columns"):
        state.decision_function(np.zeros(3))


def test_halving_plan_follows_sklearn_rounds_and_skips_tiny_ones():
    from cttm.models.svm import _halving_plan

    # 16 points, factor 3: 1 + floor(log3 16) = 3 rounds at 1/9, 1/3, all rows
    assert _halving_plan(16, 1800, 3, 100) == [1 / 9, 1 / 3, 1.0]
    assert _halving_plan(16, 600, 3, 100) == [1 / 3, 1.0]  # 600/9 < 100 rows
    assert _halving_plan(16, 200, 3, 100) == [1.0]
    assert _halving_plan(1, 5000, 3, 100) == [1.0]


def test_halving_search_ends_on_all_rows_and_is_deterministic():
    X, y, g = _rows(seed=3, n=600, groups=6, shift=1.0)
    grid = ((-3, -1, 1), (-5, -3, -1))
    state, search = fit_rbf_svm(X, y, g, grid=grid, inner_folds=3, search="halving")
    again, _ = fit_rbf_svm(X, y, g, grid=grid, inner_folds=3, search="halving")
    np.testing.assert_array_equal(state.dual_coef, again.dual_coef)
    assert search["search"] == "halving" and search["rounds"] == 2  # 400 rows: 1/3 and all
    rows = np.array(search["grid_rows"])
    gi = search["gamma_values"].index(search["gamma"])
    ci = search["c_values"].index(search["C"])
    full = rows.max()
    assert full == 400 and rows[gi, ci] == full
    assert set(np.unique(rows)) == {134, 400}  # a third of each class, then every row
    assert (rows == full).sum() == 3  # ceil(9 / 3) points go on to the last round
    # the chosen point has the best F1 among those that reached all rows
    scores = np.array(search["grid_f1"])
    assert search["f1_give_cv"] == scores[rows == full].max()
    _, ex = fit_rbf_svm(X, y, g, grid=grid, inner_folds=3)
    # at all rows the shared points score exactly as in the exhaustive search
    for g_, c_ in zip(*np.nonzero(rows == full), strict=True):
        assert scores[g_, c_] == ex["grid_f1"][g_][c_]


def test_unknown_search_is_a_config_error():
    from cttm.exceptions import ConfigError

    X, y, g = _rows()
    with pytest.raises(ConfigError, match="'search' parameter"):
        fit_rbf_svm(X, y, g, grid=GRID, search="random")


def test_threads_do_not_change_the_search():
    X, y, g = _rows(seed=4, shift=1.0)
    a, ra = fit_rbf_svm(X, y, g, grid=GRID, inner_folds=3, n_jobs=1)
    b, rb = fit_rbf_svm(X, y, g, grid=GRID, inner_folds=3, n_jobs=2)
    np.testing.assert_array_equal(a.dual_coef, b.dual_coef)
    assert ra["grid_f1"] == rb["grid_f1"] and (a.platt_a, a.platt_b) == (b.platt_a, b.platt_b)


# -- the 'path' search ---------------------------------------------------------------------
PATH_GRID = ((-5, -3, -1, 1, 3), (-7, -5, -3, -1, 1))


def test_path_without_start_is_the_exhaustive_search():
    X, y, g = _rows(seed=5, n=120, shift=1.0)
    a, ra = fit_rbf_svm(X, y, g, grid=PATH_GRID, inner_folds=3, search="path")
    b, rb = fit_rbf_svm(X, y, g, grid=PATH_GRID, inner_folds=3)
    np.testing.assert_array_equal(a.dual_coef, b.dual_coef)
    assert ra["grid_f1"] == rb["grid_f1"] and ra["points_scored"] == 25 == rb["points_scored"]
    np.testing.assert_array_equal(ra["oof_decision"], rb["oof_decision"])


@pytest.mark.parametrize("start", [(2.0 ** -5, 2.0 ** -7), (2.0 ** 3, 2.0 ** 1),
                                   (2.0 ** -1, 2.0 ** -3)])
def test_path_climbs_to_a_local_best_scoring_points_as_the_exhaustive_search(start):
    X, y, g = _rows(seed=6, n=120, shift=0.8)
    state, rec = fit_rbf_svm(X, y, g, grid=PATH_GRID, inner_folds=3, search="path",
                             start=start)
    _, ex = fit_rbf_svm(X, y, g, grid=PATH_GRID, inner_folds=3)
    scores = np.array([[np.nan if v is None else v for v in row] for row in rec["grid_f1"]])
    seen = ~np.isnan(scores)
    assert rec["search"] == "path" and rec["points_scored"] == seen.sum() < 25
    # every point the path scored has exactly the exhaustive search's score
    np.testing.assert_array_equal(scores[seen], np.array(ex["grid_f1"])[seen])
    # it starts at `start` and stops where no neighbour scores better
    s_gi = int(np.argmin(np.abs(np.log2(rec["gamma_values"]) - np.log2(start[1]))))
    s_ci = int(np.argmin(np.abs(np.log2(rec["c_values"]) - np.log2(start[0]))))
    assert seen[s_gi, s_ci]
    gi, ci = rec["gamma_values"].index(rec["gamma"]), rec["c_values"].index(rec["C"])
    hood = scores[max(0, gi - 1):gi + 2, max(0, ci - 1):ci + 2]
    assert np.all(seen[max(0, gi - 1):gi + 2, max(0, ci - 1):ci + 2])
    assert rec["f1_give_cv"] == np.nanmax(hood) == scores[gi, ci]
    # the chosen point's SVM is the one the exhaustive search would fit there
    grid_point = ((int(np.log2(rec["C"])),), (int(np.log2(rec["gamma"])),))
    same, _ = fit_rbf_svm(X, y, g, grid=grid_point, inner_folds=3)
    np.testing.assert_array_equal(state.dual_coef, same.dual_coef)


# -- the path's climb neighbourhood -----------------------------------------------------------
WITH_DIAGONALS = [(dg, dc) for dg in (-1, 0, 1) for dc in (-1, 0, 1)]
ALONG_THE_AXES = [(0, 0), (-1, 0), (1, 0), (0, -1), (0, 1)]


def _replayed_climb(scores, start, offsets):
    """The climb on known scores, written out independently: (chosen, every point scored).

    Ties go to the smaller C, then the smaller γ: grid indices ascend with both.
    """
    seen, current = set(), start
    while True:
        hood = [(current[0] + dg, current[1] + dc) for dg, dc in offsets]
        hood = [p for p in hood if 0 <= p[0] < scores.shape[0] and 0 <= p[1] < scores.shape[1]]
        seen.update(hood)
        best = min(hood, key=lambda p: (-scores[p], p[1], p[0]))
        if best == current:
            return current, seen
        current = best


def _scored(record):
    return {(gi, ci) for gi, row in enumerate(record["grid_f1"])
            for ci, v in enumerate(row) if v is not None}


@pytest.mark.parametrize("neighbourhood,offsets", [(8, WITH_DIAGONALS), (4, ALONG_THE_AXES)])
@pytest.mark.parametrize("start", [(0, 0), (4, 4), (2, 2), (1, 3)])
def test_path_climb_scores_exactly_its_neighbourhood_and_stops_at_its_local_best(
        neighbourhood, offsets, start):
    # The climb on the inner-CV scores of the exhaustive search, replayed independently
    # with 8 (diagonals too) or 4 (same C or same γ) neighbours, scores the same points
    # and stops at the same point as fit_rbf_svm.
    X, y, g = _rows(seed=6, n=120, shift=0.8)
    _, ex = fit_rbf_svm(X, y, g, grid=PATH_GRID, inner_folds=3)
    c_values, gamma_values = ex["c_values"], ex["gamma_values"]
    state, rec = fit_rbf_svm(X, y, g, grid=PATH_GRID, inner_folds=3, search="path",
                             start=(c_values[start[1]], gamma_values[start[0]]),
                             neighbourhood=neighbourhood)
    chosen, seen = _replayed_climb(np.array(ex["grid_f1"]), start, offsets)
    assert rec["search"] == "path" and rec["neighbourhood"] == neighbourhood
    assert _scored(rec) == seen and rec["points_scored"] == len(seen)
    assert (gamma_values.index(rec["gamma"]), c_values.index(rec["C"])) == chosen
    same, _ = fit_rbf_svm(X, y, g, grid=((int(np.log2(rec["C"])),),
                                         (int(np.log2(rec["gamma"])),)), inner_folds=3)
    np.testing.assert_array_equal(state.dual_coef, same.dual_coef)


def test_four_neighbour_climb_skips_the_diagonals():
    # From the centre of the grid the 8-neighbour climb's first step scores the diagonal
    # points too; the 4-neighbour climb scores only those sharing the C or the γ of a
    # point it stood on, so it scores fewer points here.
    X, y, g = _rows(seed=6, n=120, shift=0.8)
    c_values, gamma_values = grid_values(PATH_GRID)
    start = (float(c_values[2]), float(gamma_values[2]))
    _, eight = fit_rbf_svm(X, y, g, grid=PATH_GRID, inner_folds=3, search="path",
                           start=start)
    _, four = fit_rbf_svm(X, y, g, grid=PATH_GRID, inner_folds=3, search="path",
                          start=start, neighbourhood=4)
    assert {(1, 1), (1, 3), (3, 1), (3, 3)} <= _scored(eight)
    assert four["points_scored"] < eight["points_scored"]
    assert eight["neighbourhood"] == 8 and four["neighbourhood"] == 4


@pytest.mark.parametrize("grid", [((-5, -3, -1, 1, 3), (-3,)), ((-1,), (-7, -5, -3, -1, 1))])
@pytest.mark.parametrize("start", [None, "corner"])
def test_four_and_eight_neighbour_climbs_agree_where_there_are_no_diagonals(grid, start):
    # On a one-row or one-column grid (and without a start: the whole grid) both
    # neighbourhoods are the same points: the same search, bit for bit.
    X, y, g = _rows(seed=6, n=120, shift=0.8)
    c_values, gamma_values = grid_values(grid)
    point = None if start is None else (float(c_values[-1]), float(gamma_values[-1]))
    a, ra = fit_rbf_svm(X, y, g, grid=grid, inner_folds=3, search="path", start=point)
    b, rb = fit_rbf_svm(X, y, g, grid=grid, inner_folds=3, search="path", start=point,
                        neighbourhood=4)
    assert (ra.pop("neighbourhood"), rb.pop("neighbourhood")) == (8, 4)
    np.testing.assert_array_equal(ra.pop("oof_decision"), rb.pop("oof_decision"))
    np.testing.assert_array_equal(ra.pop("oof_tested"), rb.pop("oof_tested"))
    assert ra == rb
    np.testing.assert_array_equal(a.dual_coef, b.dual_coef)
    assert (a.intercept, a.platt_a, a.platt_b) == (b.intercept, b.platt_a, b.platt_b)


def test_default_neighbourhood_is_the_eight_neighbour_climb_and_only_path_records_it():
    X, y, g = _rows(seed=6, n=120, shift=0.8)
    start = (2.0 ** -1, 2.0 ** -3)
    a, ra = fit_rbf_svm(X, y, g, grid=PATH_GRID, inner_folds=3, search="path", start=start)
    b, rb = fit_rbf_svm(X, y, g, grid=PATH_GRID, inner_folds=3, search="path", start=start,
                        neighbourhood=8)
    assert ra["neighbourhood"] == 8 and ra["grid_f1"] == rb["grid_f1"]
    np.testing.assert_array_equal(a.dual_coef, b.dual_coef)
    for search in ("exhaustive", "halving"):
        _, rec = fit_rbf_svm(X, y, g, grid=PATH_GRID, inner_folds=3, search=search,
                             neighbourhood=4)
        assert "neighbourhood" not in rec


@pytest.mark.parametrize("bad", [6, 0, "4", 4.0, True, None])
def test_bad_neighbourhood_is_a_config_error_naming_the_choices(bad):
    X, y, g = _rows()
    for search in ("path", "exhaustive"):
        with pytest.raises(ConfigError, match=r"'neighbourhood' parameter must be one of 8, 4"):
            fit_rbf_svm(X, y, g, grid=PATH_GRID, search=search, start=(2.0 ** -1, 2.0 ** -3),
                        neighbourhood=bad)


def test_estimators_refuse_a_bad_neighbourhood_before_fitting_anything():
    from cttm.config import CTTMConfig, FeatureConfig
    from cttm.data.synthetic import SimulatorConfig, simulate
    from cttm.models.cttm import CTTMClassifier
    from cttm.models.cttm_plus import CTTMPlusClassifier
    from cttm.models.ishii import IshiiClassifier

    ev = simulate(SimulatorConfig(n_subjects=2, n_trials=1), seed=1).events
    cfg = CTTMConfig(features=FeatureConfig(n_selected=2))
    for model in (IshiiClassifier(neighbourhood=5), CTTMClassifier(cfg, neighbourhood=5),
                  CTTMPlusClassifier(cfg, neighbourhood=5)):
        with pytest.raises(ConfigError, match="'neighbourhood' parameter"):
            model.fit(list(ev.X), ev.y, groups=ev.subjects)
        assert not hasattr(model, "feature_extractor_") and not hasattr(model, "fronts_")


def test_path_start_must_be_on_the_grid():
    X, y, g = _rows()
    with pytest.raises(ConfigError, match="not on the search grid"):
        fit_rbf_svm(X, y, g, grid=PATH_GRID, search="path", start=(3.0, 0.5))
    with pytest.raises(ConfigError, match="'start' parameter"):
        fit_rbf_svm(X, y, g, grid=PATH_GRID, search="path", start="big")


def test_search_order_walks_down_from_the_longest_prefix_for_path_only():
    from cttm.models.svm import search_order

    taus = np.array([0.1, 0.5, 1.0])
    assert search_order(taus, "path") == [2, 1, 0]
    assert search_order(taus, "exhaustive") == [0, 1, 2]


@pytest.mark.parametrize("neighbourhood", [8, 4])
def test_ishii_path_fits_each_tau_from_the_next_longer_taus_choice(neighbourhood):
    from cttm._prefix import truncate_events
    from cttm.data.synthetic import SimulatorConfig, simulate
    from cttm.models.ishii import IshiiClassifier

    ev = simulate(SimulatorConfig(n_subjects=4, n_trials=2), seed=1).events
    taus = (0.2, 0.6, 1.0)
    model = IshiiClassifier(channel_names=ev.channel_names, taus=taus, search="path",
                            neighbourhood=neighbourhood,
                            random_state=0).fit(ev.X, ev.y, groups=ev.subjects)
    start = None
    for t in (2, 1, 0):
        desc = model.transform_descriptors(truncate_events(ev.X, taus[t]))
        state, rec = fit_rbf_svm(desc, ev.y, ev.subjects, search="path", start=start,
                                 random_state=0, inner_folds=5, neighbourhood=neighbourhood)
        start = (rec["C"], rec["gamma"])
        np.testing.assert_array_equal(model.models_[t].dual_coef, state.dual_coef)
        assert model.search_[t]["C"] == rec["C"] and model.search_[t]["gamma"] == rec["gamma"]
        assert model.search_[t]["points_scored"] == rec["points_scored"]
        assert model.search_[t]["neighbourhood"] == neighbourhood


@pytest.mark.parametrize("n_give", [13, 30, 47])
def test_resolved_balanced_weights_fit_exactly_as_scikit_learns(n_give):
    # The search hands libsvm 'balanced' already resolved: the weights, and so every fit,
    # must be bit-identical to SVC(class_weight="balanced") on imbalanced labels too.
    from sklearn.utils.class_weight import compute_class_weight

    from cttm.models.svm import _libsvm_class_weight

    rng = np.random.default_rng(n_give)
    y = np.zeros(60, dtype=np.int64)
    y[rng.choice(60, n_give, replace=False)] = 1
    X = rng.normal(size=(60, 4)) + 0.8 * y[:, None]
    weights = _libsvm_class_weight(y, "balanced")
    np.testing.assert_array_equal([weights[0], weights[1]],
                                  compute_class_weight("balanced", classes=np.array([0, 1]), y=y))
    assert _libsvm_class_weight(y, None) is None
    K = np.exp(-0.3 * ((X[:, None, :] - X[None, :, :]) ** 2).sum(-1))
    ours = SVC(kernel="precomputed", C=2.0, class_weight=weights).fit(K, y)
    theirs = SVC(kernel="precomputed", C=2.0, class_weight="balanced").fit(K, y)
    np.testing.assert_array_equal(ours.support_, theirs.support_)
    np.testing.assert_array_equal(ours.dual_coef_, theirs.dual_coef_)
    np.testing.assert_array_equal(ours.intercept_, theirs.intercept_)


def _sklearn_fold_tasks(D, y, folds, points, c_values, gamma_values, class_weight, n_jobs,
                        score, kernel_cache=None):
    # The search's fits as scikit-learn runs them: SVC resolving class_weight itself on
    # each inner fold's kernel blocks.
    out = {}
    for gi, ci in points:
        K = np.exp(-gamma_values[gi] * D)
        out[(gi, ci)] = []
        for train, test in folds:
            svc = SVC(kernel="precomputed", C=c_values[ci], class_weight=class_weight).fit(
                K[np.ix_(train, train)], y[train])
            dec = svc.decision_function(K[np.ix_(test, train)])
            out[(gi, ci)].append((dec, score(y[test], dec > 0)))
    return out


@pytest.mark.skipif(platform.machine().lower() not in ("x86_64", "amd64"),
                    reason="bit-exactness with libsvm is claimed on x86-64 only (see _smo)")
@pytest.mark.parametrize("class_weight", ["balanced", None])
@pytest.mark.parametrize("search", ["exhaustive", "halving", "path"])
def test_search_equals_the_search_with_sklearn_svc(monkeypatch, search, class_weight):
    # The search's fits run libsvm's solver compiled on a shared float32 Q (cttm.models._smo)
    # with the class weights resolved once: the whole search equals the one fitting
    # scikit-learn's SVC on every block — same scores, out-of-fold decisions and state.
    import cttm.models.svm as svm_module

    X, y, g = _rows(seed=3, n=80, groups=8, d=5, shift=1.0)
    y = y.copy()
    y[:14] = 0  # imbalanced classes: the weights differ from 1
    kw = dict(grid=GRID, search=search, random_state=0, class_weight=class_weight,
              start=(2.0 ** 1, 2.0 ** -1) if search == "path" else None)
    state, record = fit_rbf_svm(X, y, g, **kw)
    monkeypatch.setattr(svm_module, "_fold_tasks", _sklearn_fold_tasks)
    state_ref, record_ref = fit_rbf_svm(X, y, g, **kw)
    assert record["grid_f1"] == record_ref["grid_f1"]
    assert record["points_scored"] == record_ref["points_scored"]
    np.testing.assert_array_equal(record["oof_decision"], record_ref["oof_decision"])
    np.testing.assert_array_equal(state.dual_coef, state_ref.dual_coef)
    np.testing.assert_array_equal(state.support_vectors, state_ref.support_vectors)
    assert (state.intercept, state.platt_a, state.platt_b) == (
        state_ref.intercept, state_ref.platt_a, state_ref.platt_b)
    # and the final fit on all rows (the compiled solver in both runs above) is SVC's
    Z = _standardised(X)
    K = np.exp(-record["gamma"] * euclidean_distances(Z, squared=True))
    svc = SVC(kernel="precomputed", C=record["C"], class_weight=class_weight).fit(K, y)
    np.testing.assert_array_equal(state.support_vectors, Z[svc.support_])
    np.testing.assert_array_equal(state.dual_coef, svc.dual_coef_[0])
    assert state.intercept == svc.intercept_[0]


def test_default_searches_are_the_ones_the_published_results_ran():
    # CTTM searches exhaustively (the path lost on blink and watch with its descriptors);
    # Ishii's and CTTM+'s descriptors passed the path's check on every dataset, Ishii's
    # with the 4-neighbour climb too (CTTM's failed it on the simulator: 8 for the path).
    from cttm.models.cttm import CTTMClassifier
    from cttm.models.cttm_plus import CTTMPlusClassifier
    from cttm.models.ishii import IshiiClassifier

    assert CTTMClassifier().search == "exhaustive"
    assert IshiiClassifier().search == CTTMPlusClassifier().search == "path"
    assert CTTMClassifier().neighbourhood == CTTMPlusClassifier().neighbourhood == 8
    assert IshiiClassifier().neighbourhood == 4


def test_labels_other_than_0_and_1_are_a_clear_error():
    X, y, g = _rows(seed=12)
    with pytest.raises(DataError, match="0 \\(keep\\) and 1 \\(give\\)"):
        fit_rbf_svm(X, y + 1, g, grid=GRID, inner_folds=3)


def test_a_state_pickles_without_its_derived_cache():
    import pickle

    X, y, g = _rows(seed=13)
    state, _ = fit_rbf_svm(X, y, g, grid=GRID, inner_folds=3)
    Xt = np.random.default_rng(14).normal(size=(5, 3))
    before = state.decision_function(Xt)  # fills the transposed support vectors
    data = pickle.dumps(state)
    back = pickle.loads(data)
    assert "_sv_columns" not in vars(back)
    assert len(data) < state.support_vectors.nbytes * 1.5 + 4096
    np.testing.assert_array_equal(back.decision_function(Xt), before)


@pytest.mark.parametrize("in_place", [False, True])
def test_the_kernel_made_in_one_array_equals_exp_of_minus_gamma_d_to_the_bit(in_place):
    """The search and the refit make exp(−γ·D) without numpy's temporary (half the memory of
    a window-mode fit); the values must be those of np.exp(-gamma * D), bit for bit."""
    from sklearn.metrics.pairwise import euclidean_distances

    from cttm.models.svm import rbf_kernel_from_distances

    rng = np.random.default_rng(3)
    D = euclidean_distances(rng.normal(size=(301, 40)), squared=True)
    for gamma in (2.0 ** -9, 0.37, 3.0):
        want = np.exp(-gamma * D)
        work = D.copy()
        got = rbf_kernel_from_distances(work, gamma, out=work if in_place else None)
        assert np.array_equal(got.view(np.int64), want.view(np.int64))
        assert (got is work) == in_place


def test_the_search_gives_the_same_choice_and_decisions_for_any_thread_count():
    """Folds' Q matrices are made n_jobs at a time; the result must not depend on it."""
    rng = np.random.default_rng(5)
    X = rng.normal(size=(120, 6))
    y = (X[:, 0] + 0.8 * rng.normal(size=120) > 0).astype(int)
    groups = np.repeat(np.arange(6), 20)
    runs = [fit_rbf_svm(X, y, groups, n_jobs=j, inner_folds=5) for j in (1, 2, 3)]
    for state, record in runs[1:]:
        assert record["grid_f1"] == runs[0][1]["grid_f1"]
        assert np.array_equal(record["oof_decision"], runs[0][1]["oof_decision"])
        assert np.array_equal(state.dual_coef, runs[0][0].dual_coef)
