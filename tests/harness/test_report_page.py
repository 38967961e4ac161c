"""The report's page in a real browser: Debian's chromium (scripts/setup.sh installs it) renders a small
report headless; every image and animation decodes, every internal link resolves, the results table sorts
and filters, nothing is fetched, and it renders in under 5 s. Without chromium the test fails as missing
(as a missing YADE fails its tests), never passes."""

from __future__ import annotations

import json
import re
import shutil
import subprocess

import pytest

from edem.cli import main as edem

CHECK = """
<script>
window.addEventListener('load', function () {
  var loaded = performance.now();
  var images = Array.prototype.slice.call(document.images);
  var bad = images.filter(function (img) { return !(img.complete && img.naturalWidth > 0); })
                  .map(function (img) { return img.alt; });
    var links = Array.prototype.slice.call(document.querySelectorAll('a[href^="#"]'));
    var broken = links.map(function (a) { return a.getAttribute('href').slice(1); })
                      .filter(function (id) { return !document.getElementById(id); });
    var table = document.getElementById('results'), filter = document.getElementById('results-filter');
    var rows = table.tBodies[0].rows, total = rows.length;
    filter.value = 'pymunk:64';
    filter.dispatchEvent(new Event('input'));
    var shown = Array.prototype.filter.call(rows, function (r) { return r.style.display !== 'none'; });
    var matching = shown.every(function (r) { return r.textContent.indexOf('pymunk:64') >= 0; });
    table.tHead.rows[0].cells[1].click();
    var first = rows[0].cells[1].textContent, last = rows[rows.length - 1].cells[1].textContent;
    var out = document.createElement('pre');
    out.id = 'check';
    out.textContent = JSON.stringify({load_ms: loaded, images: images.length, bad_images: bad,
      links: links.length, broken_links: broken, rows: total, shown: shown.length, matching: matching,
      sorted: first <= last, resources: performance.getEntriesByType('resource').map(function (r) {
        return r.name; })});
    document.body.appendChild(out);
});
</script>
"""


def _chromium() -> str:
    for name in ("chromium", "chromium-browser"):
        if path := shutil.which(name):
            return path
    pytest.fail("MISSING: chromium is not installed, so the report's browser check cannot run (run "
                "scripts/setup.sh as root, or apt-get install -y chromium)", pytrace=False)


@pytest.mark.slow
def test_the_page_renders_in_chromium(tmp_path, capsys):
    browser = _chromium()
    out = tmp_path / "report"
    assert edem(["validate", "--cases", "collide_headon", "--engines", "edem,analytic,pymunk",
                 "--workers", "1", "--out", str(out)]) == 0
    print(capsys.readouterr().out)
    page = (out / "index.html").read_text()
    assert "src='plots/" not in page and "http" not in re.sub(r"<p>.*?</p>", "", page, flags=re.S)[:2000]
    (tmp_path / "checked.html").write_text(page.replace("</body>", CHECK + "</body>"))
    proc = subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu",
                           "--virtual-time-budget=20000", "--dump-dom", (tmp_path / "checked.html").as_uri()],
                          capture_output=True, text=True, timeout=120, check=False)
    found = re.search(r"<pre id=\"check\">(.*?)</pre>", proc.stdout, re.S)
    assert found, proc.stderr[-2000:]
    got = json.loads(found.group(1).replace("&quot;", '"').replace("&amp;", "&"))
    print(got)
    assert got["images"] >= 4 and got["bad_images"] == []   # trajectories, energy, animation, frontier, ...
    assert "collide_headon animation" in page or "side by side" in page
    assert got["links"] > 10 and got["broken_links"] == []
    assert 0 < got["shown"] < got["rows"] and got["matching"] and got["sorted"]
    assert got["resources"] == []   # nothing fetched: self-contained
    assert got["load_ms"] < 5000
