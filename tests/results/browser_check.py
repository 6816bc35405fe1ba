"""Headless Chromium for the page tests: run a page, collect its JavaScript errors, screenshot.

JavaScript errors are caught by a probe script injected into a copy of the page, first
thing in <head>: it records ``window.onerror``, unhandled promise rejections (meshcat runs
every scene command inside a ``fetch().then()``, so a failing command surfaces only there)
and ``console.error``; once the page has run, ``REPORT_JS`` (a function body with the
page's ``report`` object in scope) adds what the test wants to know, and the report goes
out as one ``console.log`` line that Chromium writes to stderr. No line means the page
never ran. Chromium's own stderr is full of harmless "ERROR:" lines (D-Bus, GPU), so it
is not grepped for "Error"; only page-level "Uncaught" is checked as a second net.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import tempfile
from pathlib import Path

import numpy as np

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
if CHROMIUM is None and os.environ.get("UNLOADER_REQUIRE_BROWSER"):
    raise RuntimeError("UNLOADER_REQUIRE_BROWSER is set (as .ci/run does) but chromium is not installed")
SKIP_REASON = "chromium is not installed (apt-get install chromium; .ci/run does)"


def probe(report_js: str, delay_ms: int = 1500) -> str:
    """The probe ``<script>``: error capture now, ``report_js`` ``delay_ms`` after load."""
    return """<script>
window.__errors = [];
window.addEventListener("error", e => window.__errors.push("error: " + e.message));
window.addEventListener("unhandledrejection", e => window.__errors.push("unhandled rejection: " + e.reason));
(function () { const original = console.error; console.error = function (...args) {
  window.__errors.push("console.error: " + args.join(" ")); original.apply(console, args); }; })();
window.addEventListener("load", () => setTimeout(() => {
  const report = {errors: window.__errors, external: []};
  try { (function (report) { REPORT_JS })(report); } catch (e) { report.errors.push("probe: " + e); }
  performance.getEntriesByType("resource").forEach(r => {
    if (!/^(data|file|blob|about):/.test(r.name)) report.external.push(r.name); });
  console.log("UNLOADER_PROBE " + JSON.stringify(report));
}, DELAY));
</script>""".replace("REPORT_JS", report_js).replace("DELAY", str(delay_ms))


def chromium(url: str, screenshot: Path, *, size=(800, 600), attempts: int = 3, timeout_s: float = 60.0,
             budget_ms: int = 5000) -> str:
    """Run headless Chromium on ``url``; its stderr (console messages included).

    Headless Chromium very occasionally hangs at start-up on a loaded machine (seen once in
    CI, where the same page renders in 3 s otherwise): a run that outlives ``timeout_s`` is
    killed with its whole process group and retried with a fresh profile.
    """
    for attempt in range(1, attempts + 1):
        profile = tempfile.mkdtemp(prefix="unloader-chromium-")
        command = [
            CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
            "--disable-quic", "--no-first-run", "--disable-background-networking", "--disable-component-update",
            "--disable-sync", "--host-resolver-rules=MAP * ~NOTFOUND",  # any network access fails
            f"--user-data-dir={profile}",
            f"--screenshot={screenshot}", f"--window-size={size[0]},{size[1]}", f"--virtual-time-budget={budget_ms}",
            "--enable-logging=stderr", "--v=0", url,
        ]
        process = subprocess.Popen(
            command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL,
            text=True, start_new_session=True,
        )
        try:
            _, stderr = process.communicate(timeout=timeout_s)
            return stderr
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.communicate()
            if attempt == attempts:
                raise
        finally:
            shutil.rmtree(profile, ignore_errors=True)
    raise AssertionError("unreachable")


def run_page(page: Path, report_js: str, screenshot: Path, **options) -> tuple[dict, str]:
    """Open a probed copy of ``page``; (the probe's report, Chromium's stderr)."""
    probed = page.with_name(page.stem + ".probed.html")
    probed.write_text(page.read_text().replace("<head>", "<head>" + probe(report_js, options.pop("delay_ms", 1500)), 1))
    stderr = chromium(probed.as_uri(), screenshot, **options)
    lines = [line for line in stderr.splitlines() if "UNLOADER_PROBE" in line]
    assert lines, f"the page never reported (no probe line); chromium said:\n{stderr[-3000:]}"
    report = json.loads(lines[-1][lines[-1].index("{"): lines[-1].rindex("}") + 1])
    return report, stderr


def uncaught(stderr: str) -> list[str]:
    """Console lines with an uncaught error."""
    return [line for line in stderr.splitlines() if "CONSOLE" in line and "Uncaught" in line]


def pixels(png: Path) -> np.ndarray:
    """The screenshot as an (H, W, 3) uint8 array."""
    from PIL import Image

    with Image.open(png) as image:
        return np.asarray(image.convert("RGB"))
