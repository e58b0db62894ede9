"""The method registry is the one list of methods, and each estimator's parameter
constraints are declared once and checked both by `fit` and by model loading."""

import json

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

import cttm
from cttm.exceptions import ConfigError, ModelFileError
from cttm.experiment import ANCHOR_METHODS, METHODS, make_estimator
from cttm.models._modelfile import digest
from cttm.models.persist import METHOD_OF, load_model, save_model
from cttm.models.registry import (
    REGISTRY,
    estimator_class,
    make_method,
    method_info,
    method_names,
    method_of,
)

SAVEABLE = method_names(saveable=True)


def test_every_list_of_methods_is_the_registry():
    assert METHODS == tuple(m.name for m in REGISTRY)
    assert ANCHOR_METHODS == method_names(role="anchor") == ("minirocket", "teaser",
                                                             "nonmyopic")
    assert set(METHOD_OF.values()) == set(SAVEABLE)
    assert set(SAVEABLE) == set(METHODS) - set(ANCHOR_METHODS)
    for name in SAVEABLE:
        assert method_of(estimator_class(name)) == name
        assert METHOD_OF[estimator_class(name)] == name
    assert "CTTMPlusClassifier" in cttm.__all__ and cttm.CTTMPlusClassifier is \
        estimator_class("cttm-plus")


def test_unknown_methods_are_config_errors_naming_the_known_ones():
    with pytest.raises(ConfigError, match="Unknown method 'svm'; known methods are cttm, dtw"):
        method_info("svm")
    with pytest.raises(ConfigError, match="not the estimator of any method"):
        method_of(dict)


@pytest.mark.parametrize("name", SAVEABLE)
def test_make_method_passes_only_what_the_estimator_takes(name):
    est = make_method(name, channel_names=["a", "b"], sample_rate_hz=20.0, seed=3, n_jobs=1)
    params = est.get_params(deep=False)
    assert params["random_state"] == 3 and list(params["channel_names"]) == ["a", "b"]
    assert ("n_jobs" in params) == ("n_jobs" in type(est)().get_params(deep=False))
    same = make_estimator(name, channel_names=["a", "b"], seed=3, n_jobs=1)
    assert type(same) is type(est)


@pytest.mark.parametrize("name", SAVEABLE)
def test_constraints_cover_exactly_the_parameters(name):
    cls = estimator_class(name)
    assert set(cls._parameter_constraints) == set(cls().get_params(deep=False))
    # The defaults meet their own constraints.
    from cttm.models._constraints import check_parameters

    check_parameters(cls, cls().get_params(deep=False), exact=True)


def _runner_help(*args):
    from cttm.cli import app

    result = CliRunner().invoke(app, [*args, "--help"], env={"COLUMNS": "200"})
    assert result.exit_code == 0, result.output
    return " ".join(result.output.split())


@pytest.mark.parametrize("command", ["train", "train-live"])
def test_the_deploying_commands_offer_every_saveable_method(command):
    text = _runner_help(command)
    for name in SAVEABLE:
        assert name in text, (command, name)
    command_obj = typer.main.get_command(__import__("cttm.cli", fromlist=["app"]).app)
    assert command in command_obj.commands


def test_evaluate_help_names_every_method_by_its_role():
    text = _runner_help("evaluate")
    for name in METHODS:
        assert name in text, name


def test_fit_and_loading_check_the_same_constraint(tmp_path):
    from cttm.models.prefix_lr import PrefixLogisticClassifier

    rng = np.random.default_rng(0)
    X = [rng.normal(size=(12, 3)) + (k % 2) for k in range(12)]
    y = np.array([k % 2 for k in range(12)])
    with pytest.raises(ConfigError, match="'max_iter' parameter must be an int in the range"):
        PrefixLogisticClassifier(taus=(1.0,), max_iter=0).fit(X, y)
    model = PrefixLogisticClassifier(taus=(1.0,)).fit(X, y)
    path = save_model(model, tmp_path / "m.cttm.npz")
    # The same value written into the file's header (re-signed, so the digest matches) is
    # refused on loading by the same constraint.
    with np.load(path, allow_pickle=False) as archive:
        arrays = {k: archive[k] for k in archive.files}
    header = json.loads(str(arrays.pop("__header__")))
    header["params"]["max_iter"] = 0
    header["sha256"] = digest(header, arrays)
    forged = tmp_path / "forged.cttm.npz"
    np.savez_compressed(forged, __header__=np.array(json.dumps(header)), **arrays)
    with pytest.raises(ModelFileError, match="'max_iter' parameter must be an int in the range"):
        load_model(forged)
