"""The browser tests' gate (cdp.pytest_runtest_setup): without Chromium a test marked
``browser`` skips, or fails where CAGETRACK_REQUIRE_BROWSER=1 (CI, which installs it)."""

from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parent


@pytest.mark.parametrize("required, outcome", [(None, "skipped"), ("1", "errors")])
def test_a_browser_test_without_a_browser(pytester, monkeypatch, required, outcome):
    pytester.makeconftest(f"import sys\nsys.path.insert(0, {str(TESTS)!r})\n"
                          "from cdp import pytest_runtest_setup\n")
    pytester.makeini("[pytest]\nmarkers =\n    browser: needs Chromium\n")
    pytester.makepyfile("import pytest\n\n\n@pytest.mark.browser\ndef test_page():\n"
                        "    pass\n\n\ndef test_other():\n    pass\n")
    empty = pytester.mkdir("bin")
    monkeypatch.setenv("PATH", str(empty))           # no chromium to be found
    if required is None:
        monkeypatch.delenv("CAGETRACK_REQUIRE_BROWSER", raising=False)
    else:
        monkeypatch.setenv("CAGETRACK_REQUIRE_BROWSER", required)
    result = pytester.runpytest_subprocess("-ra")
    result.assert_outcomes(passed=1, **{outcome: 1})
    if required:
        result.stdout.fnmatch_lines(["*no Chromium on this machine*CAGETRACK_REQUIRE_BROWSER"
                                     "=1 requires one*"])
        assert result.ret != 0
