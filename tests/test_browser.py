"""The reports in a real browser: headless Chromium (Debian's `chromium`, software
rendering) opens (a) each recording the commands write (cross-check, validation, campaign,
map) in the Rerun web viewer, hosted by the viewer's own web server and fetching the .rrd
over HTTP, both bound to 127.0.0.1, and (b) the validation report's index.html. Each takes a
screenshot and fails on an error the page reports, on a blank page, on a view of the
blueprint the viewer does not show (read from the viewer's own state), on a broken
image. Chromium missing skips, naming the package, except where .ci/run installed it
(SR_REQUIRE_TOOLS=1). SR_SCREENSHOT_DIR=DIR keeps a small copy of each screenshot
there (the README's: SR_SCREENSHOT_DIR=docs/img)."""
import http.server
import os
import re
import signal
import subprocess
import threading
import time
from pathlib import Path
from urllib.parse import quote

import pytest
from PIL import Image, ImageChops, ImageStat
from conftest import missing_tool
from rrd_reading import Recording

import browser
from spherical_robot import cli
from spherical_robot.crosscheck import rerun_log

# one xdist worker runs this file: the report and Chromium once
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("browser")]

SHORT = "straight"
LOOPBACK = "127.0.0.1"
# every host but this machine unresolvable: the page behaves the same with or without a
# network (the viewer's web fonts and its examples list are not fetched)
OFFLINE = f"--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE {LOOPBACK}"
VIEWER_TIMEOUT = 180.0      # s: the viewer's wasm loads, then the recording streams in (software GL)
SETTLED = 1e-3             # fraction of changed pixels under which two screenshots show the same
BLANK_SPREAD = 4.0          # grey-level standard deviation below which a screenshot is blank


@pytest.fixture(scope="module")
def chromium():
    binary = browser.executable()
    if not binary:
        why = f"no Chromium (install the Debian package `{browser.PACKAGE}`)"
        missing_tool(why)
    return binary


@pytest.fixture(scope="module")
def report(fmu_dir, tmp_path_factory):
    """The validation report of the short scenario, both models."""
    out = tmp_path_factory.mktemp("report")
    assert cli.main(["report", "--out", str(out), "--fmu-dir", str(fmu_dir), "--scenario", SHORT]) == 0
    return out


def keep(screenshot: Path, name: str) -> None:
    """A small copy under $SR_SCREENSHOT_DIR, if set (the README's screenshots)."""
    folder = os.environ.get("SR_SCREENSHOT_DIR")
    if folder:
        Path(folder).mkdir(parents=True, exist_ok=True)
        image = Image.open(screenshot).convert("RGB")
        image.thumbnail((1200, 1200))
        image.quantize(colors=128).save(Path(folder) / name, optimize=True)


def changed(a: Image.Image, b: Image.Image) -> float:
    """The fraction of pixels that differ between two grey-level pictures of one size."""
    histogram = ImageChops.difference(a, b).point(lambda v: 255 if v > 8 else 0).histogram()
    return histogram[255] / (a.width * a.height)


def assert_not_blank(screenshot: Path) -> None:
    spread = ImageStat.Stat(Image.open(screenshot).convert("L")).stddev[0]
    assert spread > BLANK_SPREAD, f"{screenshot}: the page is blank (grey-level spread {spread:.2f})"


def page_errors(page: browser.Chromium) -> list[str]:
    """The page's errors but those of the offline resources: a failed load of a host other
    than this machine, and as many `Failed to fetch` errors as there were such loads."""
    errors = page.errors()
    offline = [e for e in errors if e.startswith("log: Failed to load resource")
               and not re.search(rf"\((https?://{re.escape(LOOPBACK)}[:/]|file:)", e)]
    fetches = [e for e in errors if e.startswith("console.error: TypeError: Failed to fetch")]
    return [e for e in errors if e not in offline and e not in fetches[:len(offline)]]


# ---------------------------------------------------------------- the viewer's state

def _varint(data: bytes, i: int):
    shift = value = 0
    while True:
        byte = data[i]
        i += 1
        value |= (byte & 0x7F) << shift
        shift += 7
        if not byte & 0x80:
            return value, i


def protobuf_messages(data: bytes):
    """Every (sub)message of a protobuf encoding, as the list of its UTF-8 string fields
    (the viewer state's schema is not needed: a view is a message holding its name and
    origin). Bytes that do not parse as a message count as a string only."""
    found, strings, i = [], [], 0
    while i < len(data):
        key, i = _varint(data, i)
        wire = key & 7
        if wire == 0:
            _, i = _varint(data, i)
        elif wire in (1, 5):
            i += 8 if wire == 1 else 4
        elif wire == 2:
            n, i = _varint(data, i)
            field, i = data[i:i + n], i + n
            try:
                strings.append(field.decode())
            except UnicodeDecodeError:
                pass
            try:
                found += protobuf_messages(field)
            except (IndexError, ValueError):
                pass
        else:
            raise ValueError(f"wire type {wire}")
        if i > len(data):
            raise ValueError("truncated")
    return [strings] + found


def viewer_views(page: browser.Chromium) -> list[list[str]]:
    state = page.evaluate("window._handle ? Array.from(window._handle.viewer_state()) : null", timeout=90)
    return protobuf_messages(bytes(state)) if state else []


def missing_views(messages, expected) -> list[str]:
    """The (name, origin) pairs of expected that no message of the viewer state holds."""
    return [name for name, origin in expected
            if not any(name in m and f"/{origin}" in m for m in messages)]


# ---------------------------------------------------------------- processes

def group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
        return True
    except ProcessLookupError:
        return False


class Recordings:
    """The recordings over HTTP from this process (a thread), bound to 127.0.0.1 on a free
    port, with the CORS header the viewer's fetch from its own origin needs. The viewer
    downloads the file once, as it does an .rrd at any HTTP URL; `rerun FILE --serve-web`
    would stream it instead through rerun 0.47's relay, which keeps one thread busy for as
    long as it serves a file (a full core, measured with no viewer connected): a core taken
    from Chromium and the other tests."""

    def __init__(self):
        self.paths: dict[str, Path] = {}
        self.served: list[str] = []
        owner = self

        class Handler(http.server.BaseHTTPRequestHandler):
            def do_GET(self):
                path = owner.paths.get(self.path)
                if path is None:
                    self.send_error(404)
                    return
                data = path.read_bytes()
                self.send_response(200)
                self.send_header("Content-Type", "application/octet-stream")
                self.send_header("Content-Length", str(len(data)))
                self.send_header("Access-Control-Allow-Origin", "*")
                self.end_headers()
                self.wfile.write(data)
                owner.served.append(self.path)

            def log_message(self, *args):
                pass

        self.httpd = http.server.ThreadingHTTPServer((LOOPBACK, 0), Handler)
        threading.Thread(target=self.httpd.serve_forever, daemon=True).start()

    def url(self, name: str, path: Path | None = None) -> str:
        if path is not None:
            self.paths[f"/{name}.rrd"] = path
        return f"http://{LOOPBACK}:{self.httpd.server_address[1]}/{name}.rrd"

    def stop(self):
        self.httpd.shutdown()
        self.httpd.server_close()


class Viewer:
    """The Rerun web viewer's own web server, `rerun URL --serve-web` bound to 127.0.0.1 on a
    free port: given an HTTP URL of an .rrd it hosts the viewer only (no relay, no gRPC server),
    and idles. stop() ends it and its process group (the `rerun` on PATH is a Python script
    that starts the viewer binary)."""

    def __init__(self, first_url: str):
        self.process = subprocess.Popen(
            [rerun_log.rerun_executable(), first_url, "--serve-web", "--bind", LOOPBACK, "--web-viewer-port", "0"],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
            start_new_session=True)
        self.lines, self.url = [], None
        found = threading.Event()

        def read():
            for line in self.process.stderr:
                line = re.sub(r"\x1b\[[0-9;]*m", "", line).rstrip()     # no colours
                self.lines.append(line)
                if m := re.search(r"connect at (http://\S+)", line):
                    self.url = m[1]
                    found.set()
        threading.Thread(target=read, daemon=True).start()
        if not found.wait(60):
            self.stop()
            raise RuntimeError(f"the Rerun web viewer did not start: {self.lines[-10:]}")
        self.base = self.url.split("?")[0]

    def stop(self):
        for sig in (signal.SIGTERM, signal.SIGKILL):
            if group_alive(self.process.pid):
                os.killpg(self.process.pid, sig)
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                continue
            deadline = time.monotonic() + 10
            while group_alive(self.process.pid) and time.monotonic() < deadline:
                time.sleep(0.1)
            if not group_alive(self.process.pid):
                return


# ---------------------------------------------------------------- the checks

@pytest.fixture(scope="module")
def campaign_dir(fmu_dir, tmp_path_factory):
    """A one-robot campaign of both models on the short scenario (its campaign.rrd)."""
    out = tmp_path_factory.mktemp("campaign")
    assert cli.main(["campaign", "--n", "1", "--seed", "1", "--model", "all", "--scenarios", SHORT, "--serial",
                     "--fmu-dir", str(fmu_dir), "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def map_dir(fmu_dir, tmp_path_factory):
    """A two-point map (its map.rrd)."""
    out = tmp_path_factory.mktemp("map")
    assert cli.main(["map", "--beta", "5,10", "--psi-dot", "1", "--model", "paper", "--serial",
                     "--fmu-dir", str(fmu_dir), "--out", str(out)]) == 0
    return out


# each recording a command writes, and the fewest views its blueprint has (the figures' tabs included)
RECORDINGS = {"crosscheck": (lambda r: r["report"] / "paper" / SHORT / "crosscheck.rrd", 12),
              "validation": (lambda r: r["report"] / "validation.rrd", 12),
              "campaign": (lambda r: r["campaign"] / "campaign.rrd", 5),
              "map": (lambda r: r["map"] / "map.rrd", 6)}


@pytest.fixture(params=list(RECORDINGS))
def recording_of(request):
    """(name, path, fewest views) of each recording, its command run once per module."""
    path, fewest = RECORDINGS[request.param]
    made = {"report": lambda: request.getfixturevalue("report"),
            "campaign": lambda: request.getfixturevalue("campaign_dir"),
            "map": lambda: request.getfixturevalue("map_dir")}
    which = {"crosscheck": "report", "validation": "report"}.get(request.param, request.param)
    return request.param, path({which: made[which]()}), fewest


@pytest.fixture(scope="module")
def viewer_page(chromium):
    """(recordings server, viewer server, page) shared by the four recordings: one browser
    fetches and compiles the viewer's wasm once (its HTTP cache, one origin), not once each."""
    files, viewer = Recordings(), None
    try:
        viewer = Viewer(files.url("first"))
        with browser.Chromium(chromium, extra_flags=(OFFLINE,)) as page:
            yield files, viewer, page
    finally:
        if viewer is not None:
            viewer.stop()
        files.stop()
    assert viewer is None or not group_alive(viewer.process.pid)


def test_the_recording_in_the_web_viewer(viewer_page, recording_of, tmp_path):
    files, viewer, page = viewer_page
    name, recording, fewest = recording_of
    views, _, _ = Recording(recording).blueprint()
    # every view, the figures' too (tabs behind the summary: the state lists them as well)
    expected = [(v["ViewBlueprint:display_name"][0], v["ViewBlueprint:space_origin"][0]) for v in views.values()]
    assert len(expected) >= fewest, expected
    # no text view links an image by a relative path (the viewer shows a broken image)
    assert relative_images(Recording(recording)) == []
    # both servers on this machine only: what the viewer's server printed, and where the file is
    assert re.match(rf"http://{re.escape(LOOPBACK)}:\d+\?url=http%3A%2F%2F127%2E0%2E0%2E1%3A", viewer.url), viewer.url
    source = files.url(name, recording)
    # a fresh start for each recording: no events of the last page, nothing it stored
    page.navigate("about:blank")
    page.send("Storage.clearDataForOrigin", origin=viewer.base.rstrip("/"), storageTypes="local_storage,indexeddb")
    page.forget()
    page.navigate(f"{viewer.base}?url={quote(source, safe='')}&renderer=webgl")
    deadline = time.monotonic() + VIEWER_TIMEOUT
    missing = [name for name, _ in expected]
    while missing and time.monotonic() < deadline:
        time.sleep(2)
        missing = missing_views(viewer_views(page), expected)
    assert not missing, f"views of the blueprint the viewer does not show: {missing}"
    assert files.served.count(f"/{name}.rrd") == 1, files.served
    # the viewer plays a recording from its start, and with software GL at about a tenth of
    # real time (the straight run's 5 s: about 60 s alone, over 180 s on a loaded CI machine,
    # which failed there). Its shortcut "go to end of timeline and follow" (ctrl+shift+right)
    # puts the cursor at the end at once, where the picture no longer changes
    page.key("ArrowRight", 39, page.CTRL | page.SHIFT)
    # the data: the picture settles once every chunk is drawn (the top bar is left out)
    shot, before = tmp_path / "viewer.png", None
    while time.monotonic() < deadline:
        page.screenshot(shot)
        now = Image.open(shot).convert("L")
        now = now.crop((0, 40, now.width, now.height))
        if before is not None and changed(before, now) < SETTLED:
            break
        before = now
        time.sleep(3)
    else:
        pytest.fail(f"the viewer's picture did not settle within {VIEWER_TIMEOUT:.0f} s")
    assert page.evaluate("window._handle.has_panicked()") is False, \
        page.evaluate("window._handle.panic_message()")
    assert page_errors(page) == []
    assert_not_blank(shot)
    keep(shot, f"web_viewer_{name}.png" if name != "crosscheck" else "web_viewer.png")


RELATIVE_IMAGE = re.compile(r"!\[[^\]]*\]\((?![a-z][a-z0-9+.-]*:)([^)]*)\)", re.IGNORECASE)


def relative_images(rec: Recording) -> list[str]:
    """(entity: link) of every image a text document of the recording links by a relative path."""
    return [f"{entity}: {link}" for entity, components in rec.static.items()
            for text in [components.get("TextDocument:text")] if text
            for link in RELATIVE_IMAGE.findall(text[0] if isinstance(text, list) else text)]


def test_a_planted_relative_image_link_is_found(tmp_path):
    from spherical_robot.report.recording import document_recording
    png = tmp_path / "x.png"
    Image.new("RGB", (8, 8), "white").save(png)
    path = tmp_path / "planted.rrd"
    document_recording(path, "planted", "# text\n", {"x": ("x", png)},
                       log=lambda rec: rec.log("more", __import__("rerun").TextDocument(
                           "see ![figure](x.png)", media_type="text/markdown"), static=True))
    assert relative_images(Recording(path)) == ["/more: x.png"]
    # the report's own text has its links replaced: nothing found there
    document_recording(tmp_path / "clean.rrd", "clean", "![figure](x.png)\n", {"x": ("x", png)})
    assert relative_images(Recording(tmp_path / "clean.rrd")) == []


def broken_images(page: browser.Chromium) -> list[str]:
    page.wait_for("document.readyState === 'complete' && Array.from(document.images).every(i => i.complete)", 30)
    return page.evaluate("Array.from(document.images).filter(i => i.naturalWidth === 0).map(i => i.alt)")


def test_the_html_report_in_the_browser(chromium, report, tmp_path):
    with browser.Chromium(chromium, width=1280, height=1100, extra_flags=(OFFLINE,)) as page:
        # the check itself: a page with a missing image is caught
        bad = tmp_path / "bad.html"
        bad.write_text('<html><body><p>x</p><img alt="missing" src="nothing.png"></body></html>')
        page.navigate(bad.as_uri())
        assert broken_images(page) == ["missing"]
        page.navigate((report / "index.html").as_uri())
        assert broken_images(page) == []
        figures = (report / "index.md").read_text().count("![")
        assert figures >= 2 and page.evaluate("document.images.length") == figures
        assert page.evaluate("Array.from(document.images).every(i => i.src.startsWith('data:image/png'))")
        assert "PASS" in page.evaluate("document.querySelector('table').innerText")
        shot = page.screenshot(tmp_path / "report.png")
        errors = [e for e in page_errors(page) if "nothing.png" not in e]
        assert errors == []
    assert_not_blank(shot)
    keep(shot, "html_report.png")
