"""Under ``CI`` every skip fails the run (tests/conftest.py): a missing diffusers, Graphviz or
Chromium cannot pass CI as skipped tests. Runs pytest on constructed test files with the rule."""

from pathlib import Path

import pytest

CONFTEST = Path(__file__).with_name("conftest.py")
TESTS = '''
import shutil
import pytest

def test_passes():
    pass

@pytest.mark.skipif(shutil.which("no-such-tool-anywhere") is None, reason="no-such-tool is not installed")
def test_needs_a_tool():
    pass

def test_needs_a_module():
    pytest.importorskip("no_such_module_anywhere")

@pytest.mark.xfail(reason="known", strict=True)
def test_known_failure():
    assert False
'''
MODULE_SKIP = 'import pytest\npytest.importorskip("no_such_module_anywhere")\n\ndef test_never_collected():\n    pass\n'


@pytest.fixture
def suite(pytester: pytest.Pytester) -> pytest.Pytester:
    pytester.makeconftest(CONFTEST.read_text())
    pytester.makepyfile(test_tools=TESTS, test_module_skip=MODULE_SKIP)
    return pytester


def test_under_ci_a_skip_fails_and_names_what_is_missing(suite, monkeypatch):
    monkeypatch.setenv("CI", "true")
    result = suite.runpytest("-p", "no:cacheprovider", "test_tools.py")
    # the skipif fails in setup (an error), importorskip in the call; xfail stays what it is
    result.assert_outcomes(passed=1, failed=1, errors=1, xfailed=1)
    assert result.ret != 0
    out = result.stdout.str()
    for missing in ("no-such-tool is not installed", "could not import 'no_such_module_anywhere'"):
        assert f"skipped under CI=true: {missing}" in out or f"skipped under CI=true: Skipped: {missing}" in out, missing
    # a module that skips itself at import is a collection error, which stops the run
    result = suite.runpytest("-p", "no:cacheprovider", "test_module_skip.py")
    result.assert_outcomes(errors=1)
    assert result.ret != 0 and "skipped under CI=true" in result.stdout.str()


@pytest.mark.parametrize("value", [None, "false"])
def test_outside_ci_they_stay_skips(suite, monkeypatch, value):
    if value is None:
        monkeypatch.delenv("CI", raising=False)
    else:
        monkeypatch.setenv("CI", value)
    result = suite.runpytest("-p", "no:cacheprovider")
    result.assert_outcomes(passed=1, skipped=3, xfailed=1)
    assert result.ret == 0
