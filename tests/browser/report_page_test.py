#!/usr/bin/env python3
"""report.html in a real headless Chromium (Debian `chromium`), driven over the DevTools
protocol on a pipe (--remote-debugging-pipe: NUL-separated JSON on fds 3 and 4; Python's
standard library only).

Checks: the page loads and decodes its data with no console error or exception; moving the
mouse over the viewer at pixel (X, Y) shows, for every channel, the values the EXR holds there
(read independently with oiiotool --dumpdata, printed with 9 decimals: equal within 1e-9 +
2e-7 |v|, NaN where the EXR has NaN, B - A as float32(B - A)); a screenshot of the page is not
blank (many distinct colours). Every wait is bounded. Exit 0 pass, 1 fail, 77 skipped (only
when chromium is missing; the message says so).

usage: report_page_test.py TOOL SOURCE_DIR WORK_DIR
"""
import base64
import json
import math
import os
import shutil
import struct
import subprocess
import sys
import tempfile
import time
import zlib

SKIP = 77
PIXEL = (20, 15)  # inside the volume's silhouette at 40x30 (A.A = 0.92)


def fail(msg):
    print("FAIL: " + msg)
    sys.exit(1)


class Browser:
    """Chromium with the DevTools protocol on a pipe."""

    def __init__(self, exe, profile):
        cmd_r, cmd_w = os.pipe()   # we write commands, chromium reads fd 3
        res_r, res_w = os.pipe()   # chromium writes fd 4, we read
        # The child's fds 3 and 4 (close_fds would close them after the dup2: it keeps only
        # pass_fds by number), and none of our ends of the pipes
        def child():
            for fd in (cmd_w, res_r):
                os.close(fd)
            r, w = os.dup(cmd_r), os.dup(res_w)
            os.dup2(r, 3)
            os.dup2(w, 4)
            for fd in {cmd_r, res_w, r, w} - {3, 4}:
                os.close(fd)
        self.proc = subprocess.Popen(
            [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             "--user-data-dir=" + profile, "--remote-debugging-pipe", "--window-size=1400,1000",
             "about:blank"],
            close_fds=False, preexec_fn=child,
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(cmd_r)
        os.close(res_w)
        self.out = os.fdopen(cmd_w, "wb", buffering=0)
        self.inp = res_r
        self.buf = b""
        self.next_id = 0
        self.events = []
        os.set_blocking(self.inp, False)

    def _read_message(self, deadline):
        import select
        while b"\0" not in self.buf:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError("no answer from chromium")
            ready, _, _ = select.select([self.inp], [], [], left)
            if ready:
                chunk = os.read(self.inp, 1 << 20)
                if not chunk:
                    raise EOFError("chromium closed the pipe")
                self.buf += chunk
        msg, self.buf = self.buf.split(b"\0", 1)
        return json.loads(msg)

    def call(self, method, params=None, session=None, timeout=20.0):
        self.next_id += 1
        msg = {"id": self.next_id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        self.out.write(json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + timeout
        while True:
            m = self._read_message(deadline)
            if m.get("id") == self.next_id:
                if "error" in m:
                    raise RuntimeError(method + ": " + json.dumps(m["error"]))
                return m.get("result", {})
            self.events.append(m)

    def wait_event(self, name, timeout):
        deadline = time.monotonic() + timeout
        while True:
            for e in self.events:
                if e.get("method") == name:
                    return e
            self.events.append(self._read_message(deadline))

    def close(self):
        try:
            self.call("Browser.close", timeout=5.0)
        except Exception:
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(timeout=10)


def png_pixels(data):
    """(width, height, rows of bytes per pixel) of an 8-bit RGB/RGBA PNG."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, w = 8, b"", 0
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            w, h, depth, ctype = struct.unpack(">IIBB", body[:10])
            assert depth == 8 and ctype in (2, 6), (depth, ctype)
            bpp = 3 if ctype == 2 else 4
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    raw = zlib.decompress(idat)
    stride = w * bpp
    rows, prev = [], bytearray(stride)
    for y in range(h):
        f = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - bpp] if i >= bpp else 0
            b = prev[i]
            c = prev[i - bpp] if i >= bpp else 0
            if f == 1:
                line[i] = (line[i] + a) & 255
            elif f == 2:
                line[i] = (line[i] + b) & 255
            elif f == 3:
                line[i] = (line[i] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(bytes(line))
        prev = line
    return w, h, bpp, rows


def exr_pixel(exr, x, y):
    """({channel: value} of pixel (x, y) of every part of @exr, {half channels}), by oiiotool."""
    info = subprocess.run(["oiiotool", "--info", "-v", "-a", exr], capture_output=True, text=True,
                          timeout=60).stdout
    lists = [l.split(":", 1)[1].strip().split(", ") for l in info.splitlines()
             if l.strip().startswith("channel list:")]
    # Mixed types are listed as "A.R (half)"
    halves = {n.split(" (")[0] for names in lists for n in names if n.endswith("(half)")}
    lists = [[n.split(" (")[0] for n in names] for names in lists]
    dump = subprocess.run(["oiiotool", "--dumpdata", "-a", exr], capture_output=True, text=True,
                          timeout=120).stdout
    key = "Pixel (%d, %d):" % (x, y)
    lines = [l.split(":", 1)[1].split() for l in dump.splitlines() if l.strip().startswith(key)]
    values = {}
    for names, vals in zip(lists, lines):
        for n, v in zip(names, vals):
            values.setdefault(n, float(v))
    return values, halves


def same(page_text, exr_value):
    v = float(page_text)  # 'NaN', 'inf' parse too
    if math.isnan(exr_value) or math.isnan(v):
        return math.isnan(exr_value) and math.isnan(v)
    return abs(v - exr_value) <= 1e-9 + 2e-7 * abs(exr_value)


def f32(v):
    return struct.unpack("f", struct.pack("f", v))[0]


def main():
    if len(sys.argv) != 4:
        print(__doc__)
        return 2
    tool, source, work = sys.argv[1:]
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if not exe:
        print("SKIPPED: chromium is not installed (Debian: apt-get install chromium; "
              "tools/bootstrap.sh installs it), so report.html was not tested in a browser")
        return SKIP
    if not shutil.which("oiiotool"):
        fail("oiiotool (OpenImageIO tools) is needed to read the EXR independently")
    out = os.path.join(work, "report_page")
    shutil.rmtree(out, ignore_errors=True)
    run = subprocess.run([tool, "compare", os.path.join(source, "volumes/hipip_ironProt_64x64x64_uint8.nhdr"),
                          "--a", "regular:step=0.5", "--b", "cellface", "--res", "40x30",
                          "--vector-metrics", "corr:data", "-o", out],
                         capture_output=True, text=True, timeout=300)
    if run.returncode not in (0, 1):
        fail("vdb_compare failed (%d): %s %s" % (run.returncode, run.stdout, run.stderr))
    page = os.path.join(out, "report.html")
    if not os.path.isfile(page):
        fail("no report.html in " + out)
    exr, halves = exr_pixel(os.path.join(out, "compare.exr"), *PIXEL)
    if not exr:
        fail("oiiotool read nothing at pixel %s" % (PIXEL,))

    profile = tempfile.mkdtemp(prefix="vdbc_chromium_")
    browser = Browser(exe, profile)
    try:
        target = browser.call("Target.createTarget", {"url": "about:blank"})["targetId"]
        session = browser.call("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        for domain in ("Runtime", "Log", "Page"):
            browser.call(domain + ".enable", session=session)
        browser.call("Page.navigate", {"url": "file://" + os.path.abspath(page)}, session=session)
        browser.wait_event("Page.loadEventFired", 30.0)

        def evaluate(expr):
            r = browser.call("Runtime.evaluate", {"expression": expr, "returnByValue": True},
                             session=session)
            if "exceptionDetails" in r:
                fail("page script: " + json.dumps(r["exceptionDetails"]))
            return r["result"].get("value")

        deadline = time.monotonic() + 30.0
        while evaluate("document.body.dataset.ready || ''") != "1":
            if evaluate("document.body.dataset.ready || ''") == "error" or time.monotonic() > deadline:
                fail("the page did not decode its data: " + str(evaluate("document.getElementById('pixel').textContent")))
            time.sleep(0.05)

        # The mouse over pixel PIXEL of the viewer of A
        rect = evaluate("(() => { const c = document.getElementById('view-A'); c.scrollIntoView();"
                        " const r = c.getBoundingClientRect();"
                        " return [r.left + c.clientLeft, r.top + c.clientTop, c.clientWidth, c.clientHeight,"
                        " c.width, c.height]; })()")
        left, top, cw, ch, w, h = rect
        px = left + (PIXEL[0] + 0.5) * cw / w
        py = top + (PIXEL[1] + 0.5) * ch / h
        browser.call("Input.dispatchMouseEvent", {"type": "mouseMoved", "x": px, "y": py}, session=session)
        shown = evaluate("document.getElementById('pixel').textContent")
        if shown != "%d, %d" % PIXEL:
            fail("the readout shows pixel %r, not %d, %d" % ((shown,) + PIXEL))
        rows = evaluate("Array.from(document.querySelectorAll('#readout tr[data-channel]')).map(tr =>"
                        " [tr.dataset.channel, ...['a', 'b', 'd', 'v'].map(k => { const td = tr.querySelector('.' + k);"
                        " return td ? td.textContent : null; })])")
        checked = 0
        for name, a, b, d, v in rows:
            if v is not None:
                if not same(v, exr[name]):
                    fail("%s: page %s, EXR %r" % (name, v, exr[name]))
                checked += 1
                continue
            for label, text in (("A", a), ("B", b), ("diff", d)):
                if not same(text, exr[label + "." + name]):
                    fail("%s.%s: page %s, EXR %r" % (label, name, text, exr[label + "." + name]))
                checked += 1
            # B - A is float32(B - A) of the page's own A and B (the EXR's diff, exactly); a
            # half channel's A and B are shown rounded, its difference is of the floats
            if "A." + name in halves:
                continue
            if not (math.isnan(float(d)) or f32(f32(float(b)) - f32(float(a))) == f32(float(d))):
                fail("diff.%s: %s is not float32(%s - %s)" % (name, d, b, a))
        expected = len([k for k in exr if k.startswith(("A.", "B.", "diff.", "vec."))])
        if checked != expected:
            fail("the readout shows %d values, the EXR has %d channels" % (checked, expected))
        if not any(float(r[1]) > 0 for r in rows if r[0] == "A"):
            fail("pixel %s is not inside the volume (A.A = 0): the check would be weak" % (PIXEL,))

        shot = base64.b64decode(browser.call("Page.captureScreenshot", {"format": "png"}, session=session)["data"])
        with open(os.path.join(out, "report_screenshot.png"), "wb") as f:
            f.write(shot)
        sw, sh, bpp, pix = png_pixels(shot)
        colours = set()
        for row in pix[::4]:
            for i in range(0, len(row), 4 * bpp):
                colours.add(row[i:i + 3])
        if len(colours) < 50:
            fail("the screenshot (%dx%d) looks blank: %d distinct colours" % (sw, sh, len(colours)))

        errors = [e for e in browser.events if
                  e.get("method") == "Runtime.exceptionThrown" or
                  (e.get("method") == "Runtime.consoleAPICalled" and e["params"].get("type") in ("error", "assert")) or
                  (e.get("method") == "Log.entryAdded" and e["params"]["entry"].get("level") == "error")]
        if errors:
            fail("console errors: " + json.dumps(errors)[:2000])
        print("PASS: %d values at pixel %s equal the EXR's; screenshot %dx%d with %d colours; no console error"
              % (checked, PIXEL, sw, sh, len(colours)))
        return 0
    finally:
        browser.close()
        shutil.rmtree(profile, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
