"""The self-contained HTML demo report, opened in a real headless browser (Chromium).

The browser loads the page from disk with the network off and a fresh profile; a small
script added to a copy of the page checks after the load event that every figure was
decoded (``naturalWidth > 0``) and that nothing reaches past the right edge of the
window, at a desktop and at a narrow width. Without Chromium the test is skipped, unless
``MTBCTL_REQUIRE_BROWSER=1`` (set by ``.ci/run``, which installs Chromium) makes that a
failure.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from typer.testing import CliRunner

from mtbctl.cli import app
from mtbctl.report.html import markdown_to_html

runner = CliRunner()

CHECK = """<script>
window.addEventListener('load', function () {
  var vw = document.documentElement.clientWidth;
  var imgs = Array.prototype.slice.call(document.images);
  var broken = imgs.filter(function (i) { return !(i.complete && i.naturalWidth > 0); });
  var over = [];
  document.querySelectorAll('body *').forEach(function (e) {
    if (e.closest('.table-wrap') && e.className !== 'table-wrap') { return; }
    var r = e.getBoundingClientRect();
    if (r.width > 0 && r.right > vw + 1) { over.push(e.tagName + ':' + Math.round(r.right)); }
  });
  var scrolled = Array.prototype.slice.call(document.querySelectorAll('.table-wrap'))
    .filter(function (w) { return w.scrollWidth > w.clientWidth + 1; }).length;
  var out = document.createElement('pre');
  out.id = 'mtbctl-check';
  out.textContent = JSON.stringify({viewport: vw, images: imgs.length,
    broken: broken.length, over: over.slice(0, 10),
    page_scroll: document.documentElement.scrollWidth, scrolled_tables: scrolled});
  document.body.appendChild(out);
});
</script>"""


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome", "chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


def _browser_check(page: Path, tmp_path: Path, width: int) -> dict:
    exe = _chromium()
    if exe is None:
        if os.environ.get("MTBCTL_REQUIRE_BROWSER") == "1":
            pytest.fail("Chromium not found but MTBCTL_REQUIRE_BROWSER=1")
        pytest.skip("Chromium not installed (apt-get install chromium)")
    probe = tmp_path / f"probe-{width}.html"
    probe.write_text(page.read_text("utf-8").replace("</body>", CHECK + "</body>"), "utf-8")
    profile = tmp_path / f"profile-{width}"
    cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu",
           "--disable-background-networking", "--disable-component-update",
           "--disable-sync", "--no-first-run", f"--user-data-dir={profile}",
           f"--window-size={width},900", "--virtual-time-budget=10000", "--dump-dom",
           probe.as_uri()]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=180).stdout
    m = re.search(r'<pre id="mtbctl-check">(.*?)</pre>', out, re.S)
    assert m, f"the check script did not run; browser output starts {out[:300]!r}"
    return json.loads(m.group(1).replace("&quot;", '"').replace("&amp;", "&"))


@pytest.fixture(scope="module")
def demo_page(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("demo")
    res = runner.invoke(app, ["demo", "--out", str(out), "--section", "fig4_1", "--section",
                              "fig4_2", "--section", "fig4_4", "--resolution", "0.2",
                              "--quiet"])
    assert res.exit_code == 0, res.output
    return out / "report.html"


def test_demo_writes_self_contained_html(demo_page):
    text = demo_page.read_text("utf-8")
    md = demo_page.with_suffix(".md").read_text("utf-8")
    n_fig = len(re.findall(r"!\[[^\]]*\]\([^)]+\.png\)", md))
    assert n_fig >= 5
    assert text.count('src="data:image/png;base64,') == n_fig
    assert ".png\"" not in text  # no reference to a file beside the page
    assert "<table>" in text and "table-wrap" in text


@pytest.mark.parametrize("width", [1280, 700])
def test_demo_html_in_headless_chromium(demo_page, tmp_path, width):
    r = _browser_check(demo_page, tmp_path, width)
    assert r["images"] >= 5
    assert r["broken"] == 0, r
    assert r["over"] == [], r
    assert r["page_scroll"] <= r["viewport"] + 1, r
    if width >= 1280:
        assert r["scrolled_tables"] == 0, r


def test_missing_figure_is_an_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.png"):
        markdown_to_html("# t\n\n![x](nope.png)\n", tmp_path)
