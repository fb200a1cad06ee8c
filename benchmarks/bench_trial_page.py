"""Transferred bytes and time to first curve of the trial page, in headless Chromium.

A simulated 10-minute, 100 Hz session (60,000 frames) is uploaded and processed through the
application's own services, then served by gunicorn with static files collected and
compressed as in production (whitenoise). Chromium opens the trial page twice, with an
empty cache and then with a warm one, in several fresh browser profiles, and the script
prints, without asserting anything:

- bytes transferred per resource (HTML, plotly.js, scripts, the curves' envelope levels,
  the 3D view's markers) and in all, from the browser's Resource Timing ``transferSize``,
  and what was transferred before the first curve (every resource whose response ended
  before the ``uji:firstCurve`` mark);
- time to first curve: from the start of navigation to the first group's row of curves on
  screen (the ``uji:firstCurve`` mark of static/js/trial/curves.js, which draws each group as
  a figure of its own, the first one first), and to every group drawn (``uji:allCurves``:
  the other rows are drawn one by one after the first); for both, the renderer's main-thread
  busy time and the CPU seconds of all the browser's processes (both less sensitive than
  wall time to other work on the machine), read as soon as the script sees the page set
  ``#curves[data-ready]`` (the first row) and ``#curves[data-all-drawn]`` (every row): a
  little after each mark, so the first reading may hold some of the next row's drawing;
- the time the server takes to build the envelope pyramid of the result (once per result)
  and each response from it, measured in-process (CPU seconds of this process, robust to the
  machine's load, and wall time).

Everything runs in a temporary directory (SQLite database, media, collected static files);
nothing of the developer's database is touched.

Usage: python benchmarks/bench_trial_page.py [--minutes 10] [--rate 100] [--repeat 5]
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = os.environ.get("CHROMIUM_PATH", "/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
USER, PASSWORD = "bench", "bench-password-not-secret"


def configure(var_dir: Path) -> None:
    """Environment for this process and the server: everything under ``var_dir``."""
    os.environ.update(
        {
            "DJANGO_SETTINGS_MODULE": "ujiweb.settings",
            "UJIWEB_VAR_DIR": str(var_dir),
            "DJANGO_STATIC_ROOT": str(var_dir / "static"),
            "UJIWEB_MEDIA_ROOT": str(var_dir / "media"),
            "DJANGO_DEBUG": "0",
            "WHITENOISE_USE_FINDERS": "0",
            "UJIWEB_STATIC_MANIFEST": "1",  # hashed, compressed static files, as deployed
            "DJANGO_ALLOWED_HOSTS": "127.0.0.1,localhost",
        }
    )
    for name in ("DATABASE_URL", "CELERY_BROKER_URL"):
        os.environ.pop(name, None)
    sys.path.insert(0, str(ROOT))
    import django

    django.setup()


def prepare(work: Path, minutes: float, rate: float) -> str:
    """Migrate, collect static files, upload and process the session; the trial's path."""
    from django.contrib.auth import get_user_model
    from django.core.files.uploadedfile import SimpleUploadedFile
    from django.core.management import call_command
    from django.urls import reverse

    from kinematics.simulate import simulate_session, write_session
    from ujiweb.celery import app
    from ujiweb.labs import services as labs
    from ujiweb.labs.models import Role
    from ujiweb.studies import services as studies

    call_command("migrate", verbosity=0)
    call_command("collectstatic", interactive=False, verbosity=0)
    # Process in this process when the run is queued: no broker or worker needed here.
    app.conf.task_always_eager = True

    t0 = time.perf_counter()
    sim = simulate_session(seed=3, duration_s=minutes * 60.0, rate_hz=rate)
    paths = write_session(sim, work / "capture")
    print(f"simulated {minutes:g} min at {rate:g} Hz in {time.perf_counter() - t0:.1f} s; "
          f"task file {paths['task'].stat().st_size / 1e6:.1f} MB")  # fmt: skip

    user = get_user_model().objects.create_user(USER, password=PASSWORD)
    lab = labs.create_lab(name="Bench Lab")
    labs.add_member(lab=lab, user=user, role=Role.CONTRIBUTOR)

    def up(p: Path) -> SimpleUploadedFile:
        return SimpleUploadedFile(p.name, p.read_bytes(), "text/csv")

    t0 = time.perf_counter()
    session = studies.submit_session(
        user=user,
        lab=lab,
        subject=studies.SubjectSpec(code="BENCH"),
        date=dt.date.today(),
        ref1=up(paths["ref1"]),
        ref2=up(paths["ref2"]),
        trials=[studies.TrialUpload(file=up(paths["task"]), label="Long grasp", grasp_type=1)],
    )
    run = session.runs.get()
    if run.status != "succeeded":
        raise SystemExit(f"the run did not succeed: {run.status} {run.error}")
    print(f"uploaded, checked and processed in {time.perf_counter() - t0:.1f} s")
    trial = session.trials.get()
    return reverse("web:trial", args=[trial.public_id])


def server_side(repeat: int = 3) -> None:
    """In-process: building the pyramid from the stored table (what the first request of a
    result pays), then the first, coarse response from the cached pyramid."""
    from django.contrib.auth import get_user_model
    from django.core.cache import caches

    from ujiweb.processing.models import TrialResult
    from ujiweb.web import queries

    user = get_user_model().objects.get(username=USER)
    result = TrialResult.objects.get()
    try:
        from ujiweb.web import envelope
    except ImportError:  # before the envelope: every frame was sent
        size = len(queries.angles_bytes(user, result))
        print(f"angle response (every frame, float32): {size:,} bytes")
        return
    bucket = envelope.first_bucket(result.n_frames)

    def best(fn) -> tuple[float, float, object]:
        cpu = wall = float("inf")
        out = None
        for _ in range(repeat):
            c0, w0 = time.process_time(), time.perf_counter()
            out = fn()
            cpu, wall = min(cpu, time.process_time() - c0), min(wall, time.perf_counter() - w0)
        return cpu, wall, out

    def cold():
        caches["envelopes"].clear()
        return queries.envelope_pyramid(user, result)

    cpu, wall, pyramid = best(cold)
    levels = ", ".join(str(b) for b in envelope.bucket_sizes(result.n_frames))
    print(f"envelope pyramid (levels of {levels} frames per bucket) built from the stored "
          f"table in {cpu * 1e3:.0f} ms CPU ({wall * 1e3:.0f} ms wall), once per "
          "result")  # fmt: skip
    cpu, wall, body = best(lambda: queries.envelope_bytes(user, result, bucket))
    print(f"first response (buckets of {bucket} frames, whole trial): {len(body):,} bytes, "
          f"{cpu * 1e3:.1f} ms CPU ({wall * 1e3:.1f} ms wall) from the cached pyramid")  # fmt: skip
    full = len(queries.angles_bytes(user, result))
    print(f"for comparison, every frame of every angle (float32): {full:,} bytes")


def start_server(port: int, log: Path) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "gunicorn", "ujiweb.wsgi", "-b", f"127.0.0.1:{port}",
           "-w", "2", "--timeout", "120"]  # fmt: skip
    proc = subprocess.Popen(cmd, cwd=ROOT, env=os.environ.copy(), stdout=log.open("wb"),
                            stderr=subprocess.STDOUT)  # fmt: skip
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        try:
            urllib.request.urlopen(f"http://127.0.0.1:{port}/accounts/login/", timeout=1)
            return proc
        except OSError:
            time.sleep(0.2)
    proc.terminate()
    raise SystemExit(f"gunicorn did not answer; see {log}")


MEASURE = """() => {
  const nav = performance.getEntriesByType('navigation')[0];
  const mark = (n) => (performance.getEntriesByName('uji:' + n)[0] || {}).startTime;
  const first = mark('firstCurve');
  const rows = [['page (HTML)', nav.transferSize, nav.encodedBodySize, nav.decodedBodySize,
                 nav.responseEnd <= first]];
  for (const r of performance.getEntriesByType('resource')) {
    const u = new URL(r.name);
    rows.push([u.pathname + u.search, r.transferSize, r.encodedBodySize, r.decodedBodySize,
               r.responseEnd <= first]);
  }
  return { rows, firstCurve: first, allCurves: mark('allCurves'),
           anglesLoaded: mark('anglesLoaded'),
           modules: mark('modules'), dcl: nav.domContentLoadedEventEnd,
           requestStart: nav.requestStart, responseStart: nav.responseStart,
           responseEnd: nav.responseEnd,
           decimated: document.getElementById('plot-curves').dataset.decimated };
}"""


#: Renderer main-thread busy seconds (Chrome DevTools Performance domain), less sensitive
#: to other processes on the machine than the times from navigation start.
BUSY = ("TaskDuration", "ScriptDuration", "LayoutDuration")


def busy(cdp) -> dict[str, float]:
    metrics = {m["name"]: m["value"] for m in cdp.send("Performance.getMetrics")["metrics"]}
    return {k: metrics.get(k, 0.0) for k in BUSY}


def browser_cpu(browser_cdp) -> float:
    """CPU seconds (user + sys) used so far by every process of the browser (renderers, GPU,
    network service, the browser itself), from the DevTools SystemInfo domain."""
    info = browser_cdp.send("SystemInfo.getProcessInfo")["processInfo"]
    return sum(p["cpuTime"] for p in info)


def visit(page, url: str, browser_cdp) -> dict:
    cdp = page.context.new_cdp_session(page)
    cdp.send("Performance.enable")
    before, cpu0 = busy(cdp), browser_cpu(browser_cdp)
    page.goto(url)
    page.wait_for_selector("#curves[data-ready=true]", timeout=120_000)
    first, cpu1 = busy(cdp), browser_cpu(browser_cdp)
    page.wait_for_selector("#curves[data-all-drawn=true]", timeout=120_000)
    every, cpu2 = busy(cdp), browser_cpu(browser_cdp)
    m = page.evaluate(MEASURE)
    m["busy"] = {k: first[k] - before[k] for k in BUSY}
    m["cpu"] = cpu1 - cpu0
    m["busy_all"] = {k: every[k] - before[k] for k in BUSY}
    m["cpu_all"] = cpu2 - cpu0
    # Let the page load the level the plot's width needs (pages without it have no bucket).
    page.wait_for_function(
        "() => !document.getElementById('plot-curves').dataset.bucket"
        " || document.getElementById('curves').dataset.sharp === 'true'",
        timeout=120_000,
    )
    return m


def short(path: str) -> str:
    """``/static/js/trial/main.7949bc65bf7f.js`` -> ``main.js``; data URLs by their last part
    (with their query: the envelope's level and window)."""
    path, _, query = path.partition("?")
    if query:
        return path.rsplit("/", 1)[-1] + "?" + query.replace("bucket=", "b=")
    parts = path.rsplit("/", 1)[-1].split(".")
    if len(parts) >= 3 and len(parts[-2]) == 12:  # a hashed static name
        del parts[-2]
    return ".".join(parts)


def report(title: str, m: dict) -> None:
    print(f"\n{title}")
    print(f"  {'resource':<28} {'transferred':>13} {'body (wire)':>13} {'body (decoded)':>15}"
          "  before first curve")  # fmt: skip
    total = before = 0
    for name, transferred, encoded, decoded, early in m["rows"]:
        total += transferred
        before += transferred if early else 0
        print(f"  {short(name):<28} {transferred:>13,} {encoded:>13,} {decoded:>15,}  "
              f"{'yes' if early else 'no'}")  # fmt: skip
    print(f"  {'total':<28} {total:>13,}")
    print(f"  {'before the first curve':<28} {before:>13,}")
    print(f"  from navigation start: page asked {m['requestStart']:.0f} ms, its first byte "
          f"{m['responseStart']:.0f} ms, its last byte {m['responseEnd']:.0f} ms; the page's "
          f"modules start {m['modules'] or 0:.0f} ms (plotly.js evaluated); DOMContentLoaded "
          f"{m['dcl']:.0f} ms, angles in memory {m['anglesLoaded']:.0f} ms, first row of curves "
          f"on screen (time to first curve) {m['firstCurve']:.0f} ms, every row drawn "
          f"{m['allCurves']:.0f} ms; drawn as min-max envelope: {m['decimated']}")  # fmt: skip
    for what, b, cpu in (("the first curve", m["busy"], m["cpu"]),
                         ("every row was drawn", m["busy_all"], m["cpu_all"])):  # fmt: skip
        print(f"  renderer main thread busy until {what}: {b['TaskDuration']:.2f} s (script "
              f"{b['ScriptDuration']:.2f} s, layout {b['LayoutDuration']:.2f} s); the "
              f"browser's processes used {cpu:.2f} s of CPU")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--rate", type=float, default=100.0)
    parser.add_argument("--port", type=int, default=8765)
    parser.add_argument("--repeat", type=int, default=5, help="fresh browser profiles")
    args = parser.parse_args()

    print("load average (1, 5, 15 min): " + ", ".join(f"{x:.2f}" for x in os.getloadavg()))
    with tempfile.TemporaryDirectory(prefix="bench-trial-page-") as tmp:
        work = Path(tmp)
        configure(work)
        trial_path = prepare(work, args.minutes, args.rate)
        server_side()

        server = start_server(args.port, work / "gunicorn.log")
        try:
            measure_in_browser(f"http://127.0.0.1:{args.port}", trial_path, args.repeat)
        finally:
            server.terminate()
            server.wait(timeout=30)
    print("load average (1, 5, 15 min): " + ", ".join(f"{x:.2f}" for x in os.getloadavg()))


def log_in(context, base: str):
    page = context.new_page()
    page.goto(base + "/accounts/login/")
    page.fill("input[name=username]", USER)
    page.fill("input[name=password]", PASSWORD)
    page.click("button[type=submit]")
    page.wait_for_url(base + "/")
    # The login page loaded the stylesheet; clear the HTTP cache for a cold visit.
    context.new_cdp_session(page).send("Network.clearBrowserCache")
    return page


def measure_in_browser(base: str, trial_path: str, repeat: int) -> None:
    from playwright.sync_api import sync_playwright

    visits: dict[str, list[dict]] = {"cold": [], "warm": []}
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)
        browser_cdp = browser.new_browser_cdp_session()
        for i in range(repeat):
            # A new context is a new profile: empty HTTP cache and Cache Storage.
            context = browser.new_context(viewport={"width": 1280, "height": 900})
            page = log_in(context, base)
            first = visit(page, base + trial_path, browser_cdp)
            second = visit(page, base + trial_path, browser_cdp)
            visits["cold"].append(first)
            visits["warm"].append(second)
            if i == 0:
                report("cold cache (first visit)", first)
                report("warm cache (second visit, same browser)", second)
                measure_3d(page)
            context.close()
        browser.close()
    print(f"\nover {repeat} fresh browser profiles, medians (min-max) of each visit:")
    for what, mark, busy_key, cpu_key in (
        ("first curve", "firstCurve", "busy", "cpu"),
        ("every row drawn", "allCurves", "busy_all", "cpu_all"),
    ):
        for cache in ("cold", "warm"):
            ms = [v[mark] for v in visits[cache]]
            task = statistics.median(v[busy_key]["TaskDuration"] for v in visits[cache])
            cpu = statistics.median(v[cpu_key] for v in visits[cache])
            print(f"  {what}, {cache} cache: {statistics.median(ms):.0f} ms from navigation "
                  f"start ({min(ms):.0f}-{max(ms):.0f}); renderer main thread busy until "
                  f"then {task:.2f} s; CPU of the browser's processes (user + sys) "
                  f"{cpu:.2f} s")  # fmt: skip


def measure_3d(page) -> None:
    t0 = time.perf_counter()
    page.locator("#view3d").scroll_into_view_if_needed()
    page.wait_for_selector("#plot-3d[data-frames]", timeout=120_000)
    ms = (time.perf_counter() - t0) * 1e3
    shown = page.get_attribute("#plot-3d", "data-frames")
    sizes = page.evaluate(
        "() => performance.getEntriesByType('resource')"
        ".filter(r => r.name.includes('markers.bin')).map(r => r.transferSize)"
    )
    print(f"\n3D view: {shown} frames loaded, {sum(sizes):,} bytes, "
          f"drawn {ms:.0f} ms after scrolling to it")  # fmt: skip


if __name__ == "__main__":
    main()
