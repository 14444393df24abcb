"""Headless Chromium driven over the Chrome DevTools Protocol, for the browser checks
(tests/test_browser.py). The protocol runs over a pipe (`--remote-debugging-pipe`:
JSON messages separated by NUL bytes on file descriptors 3 and 4), which needs no
WebSocket client and no port: the standard library is enough, and no browser is
downloaded (Debian's `chromium` package is the browser)."""
from __future__ import annotations

import base64
import fcntl
import json
import os
import shutil
import signal
import subprocess
import tempfile
import threading
import time
from pathlib import Path

PACKAGE = "chromium"        # the Debian package .ci/run installs
# software rendering: no GPU on a CI machine; the Rerun viewer's WebGPU fails on SwiftShader,
# so the page asks for its WebGL renderer (renderer=webgl)
FLAGS = ("--headless=new", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
         "--no-first-run", "--no-default-browser-check", "--disable-extensions",
         "--disable-background-networking", "--disable-component-update", "--mute-audio",
         "--no-sandbox", "--hide-scrollbars")


def executable() -> str | None:
    """The Chromium binary: $SR_CHROMIUM, else chromium (Debian) or chromium-browser on PATH."""
    if os.environ.get("SR_CHROMIUM"):
        return os.environ["SR_CHROMIUM"]
    return shutil.which("chromium") or shutil.which("chromium-browser")


class ProtocolError(RuntimeError):
    pass


def _onto_3_and_4(read_end: int, write_end: int) -> None:
    """In the child: the pipe ends on the descriptors Chromium expects (3: commands, 4: replies),
    by way of descriptors above both, so that neither end is overwritten on the way."""
    high = [fcntl.fcntl(fd, fcntl.F_DUPFD, 10) for fd in (read_end, write_end)]
    os.dup2(high[0], 3)
    os.dup2(high[1], 4)


class Chromium:
    """One headless browser with one page; close() (or the with-block) ends the process
    and removes its profile folder, also after a failure."""

    def __init__(self, binary: str, width: int = 1600, height: int = 1000, extra_flags=()):
        self.profile = tempfile.mkdtemp(prefix="sr-chromium-")
        commands_r, self._commands = os.pipe()      # we write, Chromium reads on fd 3
        self._replies, replies_w = os.pipe()        # Chromium writes on fd 4
        self.process = subprocess.Popen(
            [binary, *FLAGS, *extra_flags, "--remote-debugging-pipe", f"--user-data-dir={self.profile}",
             f"--window-size={width},{height}", "about:blank"],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
            # kept open in the child: the preexec function puts the pipe there (it runs
            # before the child closes the other descriptors)
            pass_fds=(3, 4),
            start_new_session=True, preexec_fn=lambda: _onto_3_and_4(commands_r, replies_w))
        os.close(commands_r)
        os.close(replies_w)
        self.events: list[dict] = []
        self.stderr: list[str] = []
        self._next_id, self._results, self._cond = 0, {}, threading.Condition()
        threading.Thread(target=self._read, daemon=True).start()
        threading.Thread(target=self._drain_stderr, daemon=True).start()
        self.session = None
        try:
            page = next(t for t in self.send("Target.getTargets")["targetInfos"] if t["type"] == "page")
            self.session = self.send("Target.attachToTarget", targetId=page["targetId"],
                                     flatten=True)["sessionId"]
            for domain in ("Page", "Runtime", "Log"):
                self.send(f"{domain}.enable")
            self.send("Emulation.setDeviceMetricsOverride", width=width, height=height,
                      deviceScaleFactor=1, mobile=False)
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------ transport
    def _read(self):
        buffer = b""
        with os.fdopen(self._replies, "rb", buffering=0) as f:
            while chunk := f.read(1 << 16):
                buffer += chunk
                *messages, buffer = buffer.split(b"\0")
                for raw in messages:
                    message = json.loads(raw)
                    with self._cond:
                        if "id" in message:
                            self._results[message["id"]] = message
                        else:
                            self.events.append(message)
                        self._cond.notify_all()
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    def _drain_stderr(self):
        for line in self.process.stderr:
            self.stderr.append(line.decode(errors="replace").rstrip())

    _closed = False

    def send(self, method: str, timeout: float = 30.0, **params):
        """A command to the page (or the browser before a page is attached); its result."""
        with self._cond:
            self._next_id += 1
            ident = self._next_id
        message = {"id": ident, "method": method, "params": params}
        if self.session and not method.startswith("Target."):
            message["sessionId"] = self.session
        os.write(self._commands, json.dumps(message).encode() + b"\0")
        deadline = time.monotonic() + timeout
        with self._cond:
            while ident not in self._results:
                remaining = deadline - time.monotonic()
                if self._closed or remaining <= 0:
                    raise ProtocolError(f"{method}: no reply within {timeout} s (browser stderr: "
                                        f"{self.stderr[-5:]})")
                self._cond.wait(remaining)
            reply = self._results.pop(ident)
        if "error" in reply:
            raise ProtocolError(f"{method}: {reply['error']}")
        return reply.get("result", {})

    # ------------------------------------------------------------ page
    def navigate(self, url: str) -> None:
        result = self.send("Page.navigate", url=url)
        if result.get("errorText"):
            raise ProtocolError(f"navigate {url}: {result['errorText']}")

    def evaluate(self, expression: str, timeout: float = 30.0):
        """A JavaScript expression's value (promises awaited)."""
        result = self.send("Runtime.evaluate", timeout=timeout, expression=expression,
                           returnByValue=True, awaitPromise=True)
        if "exceptionDetails" in result:
            raise ProtocolError(f"{expression!r} threw: {result['exceptionDetails']}")
        return result["result"].get("value")

    def wait_for(self, expression: str, timeout: float, poll: float = 0.5):
        """Poll a JavaScript expression until it is truthy; its value, or None at the timeout."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            value = self.evaluate(expression)
            if value:
                return value
            time.sleep(poll)
        return None

    CTRL, SHIFT = 2, 8      # the protocol's modifier bits

    def key(self, key: str, key_code: int, modifiers: int = 0) -> None:
        """One key pressed and released in the page: `key` as the DOM names it (also its
        code), key_code its Windows virtual key code (the page's keyCode), modifiers the
        protocol's bits (CTRL | SHIFT ...)."""
        for kind in ("rawKeyDown", "keyUp"):
            self.send("Input.dispatchKeyEvent", type=kind, key=key, code=key, windowsVirtualKeyCode=key_code,
                      modifiers=modifiers)

    def screenshot(self, path) -> Path:
        data = self.send("Page.captureScreenshot", format="png", timeout=120.0)["data"]
        Path(path).write_bytes(base64.b64decode(data))
        return Path(path)

    def errors(self) -> list[str]:
        """What the page reported as an error: uncaught exceptions, console.error, error log entries."""
        found = []
        with self._cond:
            events = list(self.events)
        for e in events:
            p = e.get("params", {})
            if e.get("method") == "Runtime.exceptionThrown":
                d = p["exceptionDetails"]
                found.append("exception: " + d.get("exception", {}).get("description", d.get("text", "")))
            elif e.get("method") == "Runtime.consoleAPICalled" and p.get("type") == "error":
                found.append("console.error: " + " ".join(str(a.get("value", a.get("description", "")))
                                                          for a in p.get("args", [])))
            elif e.get("method") == "Log.entryAdded" and p["entry"].get("level") == "error":
                found.append(f"log: {p['entry'].get('text')} ({p['entry'].get('url', '')})")
        return found

    def forget(self) -> None:
        """errors() and console() report only what comes after this call."""
        with self._cond:
            self.events.clear()

    def console(self) -> list[str]:
        with self._cond:
            events = list(self.events)
        return [" ".join(str(a.get("value", a.get("description", ""))) for a in e["params"].get("args", []))
                for e in events if e.get("method") == "Runtime.consoleAPICalled"]

    # ------------------------------------------------------------ end
    def close(self) -> None:
        try:
            if self.process.poll() is None:
                try:
                    os.write(self._commands, json.dumps({"id": 0, "method": "Browser.close"}).encode() + b"\0")
                    self.process.wait(timeout=5)
                except (OSError, subprocess.TimeoutExpired):
                    pass
            # the browser leads its own process group (start_new_session): whatever is left
            # of its renderer and GPU processes goes with it
            try:
                os.killpg(self.process.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.process.wait(timeout=10)
        finally:
            try:
                os.close(self._commands)
            except OSError:
                pass
            shutil.rmtree(self.profile, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
