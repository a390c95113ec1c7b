"""The headless-Chromium check of a results folder's ``report.html``, for the tests of the
compare and campaign pages: the very functions of the run report's test
(``tests/app/output/test_report.py``: ``check_report_in_browser``, its Chromium lookup with
the skip / DRAKE_VS_REQUIRE_TOOLS=1 logic), loaded from that file so there is one copy."""
import html
import importlib.util
import os
import re

_spec = importlib.util.spec_from_file_location(
    "drake_vs_tests_run_report", os.path.join(os.path.dirname(__file__), "app", "output", "test_report.py"))
_report_tests = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_report_tests)

#: (folder, profile) -> {"images": count, "dom": text}: asserts the page loaded, every image
#: resolved and the console is silent
check_report_in_browser = _report_tests.check_report_in_browser
#: Chromium's path; skips without it (fails under DRAKE_VS_REQUIRE_TOOLS=1)
chromium = _report_tests._chromium


def local_links(page: str) -> list[str]:
    """Every ``href`` and ``src`` of the HTML text ``page``, unescaped and unquoted."""
    from urllib.parse import unquote
    return [unquote(html.unescape(v)) for v in re.findall(r'(?:src|href)="([^"]*)"', page)]


def assert_links_resolve(folder) -> list[str]:
    """Every link of ``folder``/report.html is a relative path to a file in ``folder`` (no
    external resource, nothing missing); the links."""
    page = open(os.path.join(folder, "report.html"), encoding="utf-8").read()
    links = local_links(page)
    for link in links:
        assert not re.match(r"[a-z]+:|/", link), f"not a relative link: {link}"
        assert os.path.isfile(os.path.join(folder, link)), f"broken link: {link}"
    return links
