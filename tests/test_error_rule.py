"""One exception rule: a parameter error is a ConfigError, never a DataError.

Reads the source with `ast`: a `raise DataError(...)` whose message starts with scikit-learn's
parameter wording ("The 'x' parameter ...") is a parameter error raised as a data error.
Behavioural tests of the errors a user can hit: tests/data/test_parameter_errors.py.
"""

import ast
import re
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "cttm"
# Every module of the package is held to the rule.
CHECKED = sorted(SRC.rglob("*.py"))
PARAMETER = re.compile(r"^The '\w+' parameters? ")


def parameter_errors_raised_as_data_errors(tree: ast.AST):
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Raise) and isinstance(node.exc, ast.Call)
                and getattr(node.exc.func, "id", None) == "DataError" and node.exc.args):
            continue
        first = node.exc.args[0]
        parts = first.values if isinstance(first, ast.JoinedStr) else [first]
        text = "".join(p.value for p in parts
                       if isinstance(p, ast.Constant) and isinstance(p.value, str))
        if PARAMETER.match(text):
            yield node.lineno, text


@pytest.mark.parametrize("path", CHECKED, ids=lambda p: str(p.relative_to(SRC)))
def test_parameter_errors_are_config_errors(path):
    found = list(parameter_errors_raised_as_data_errors(ast.parse(path.read_text("utf-8"))))
    assert not found, f"{path.relative_to(SRC)}: DataError for a parameter at " + ", ".join(
        f"line {line} ({text[:40]}…)" for line, text in found)


def test_the_checker_catches_one():
    bad = ast.parse('raise DataError(f"The \'rate_hz\' parameter must be positive. Got {r}.")')
    assert [line for line, _ in parameter_errors_raised_as_data_errors(bad)] == [1]
    good = ast.parse('raise ConfigError("The \'rate_hz\' parameter must be positive.")\n'
                     'raise DataError("Event 3 contains NaN at sample 0, channel 1.")')
    assert not list(parameter_errors_raised_as_data_errors(good))
    assert len(CHECKED) > 30
