#!/usr/bin/env python3
"""Drives the live-map page (crates/dash/static/index.html) in headless Chromium for the dash tests.

    dash_browser.py URL --screenshot PATH [--viewport 1280x800] [--wait located|frames:N|replay]
                    [--seek N] [--close-up] [--timeout-s 120] [--device-scale-factor 1] [--chromium PATH]

Opens URL, waits (on the page's own `window.foxhunt` state, never by sleeping) until
  located   the hunt has a verdict or an END, and a belief frame is on the screen;
  frames:N  N belief frames have been drawn;
  replay    the page got a replay hello and drew a frame;
then, with --seek N (replay), moves the time slider to tick N as a user would and waits for that
tick's frame; with --close-up, presses the map's Close up button (the 95% region fills the map).
Takes the screenshot and prints one JSON object on stdout:
  {"estimate_text", "radius_text", "state": {mode, tick, end, frames, peak, levels_max,
   estimate_cell_level, dropped}, "console_errors": [...], "missing_tiles": N}
Console errors and page errors are collected; a failed tile load (a 404 for a tile the basemap lacks,
which the protocol allows) is counted in missing_tiles instead. Exits 2 with a message on stderr on a
timeout or a browser failure.
"""
import argparse
import json
import os
import sys

try:
    from playwright.sync_api import Error as PlaywrightError
    from playwright.sync_api import TimeoutError as PlaywrightTimeout
    from playwright.sync_api import sync_playwright
except ImportError:
    print("dash_browser: this Python has no playwright (pip install -r scripts/requirements-test.txt)",
          file=sys.stderr)
    sys.exit(2)

# Without the background-networking flags Chromium keeps trying to reach Google on a closed network.
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]

WAITS = {
    "located": "f => f.frames >= 1 && (f.end !== null || (f.tick !== null && f.tick.verdict !== null))",
    "replay": "f => f.mode === 'replay' && f.frames >= 1 && f.tick !== null",
}

# Everything the test asserts on, read in the page (the heat of the estimate's cell from hello.grid).
STATE_JS = """() => {
  const f = window.foxhunt;
  let levelsMax = null, estimateLevel = null;
  if (f.levels) {
    levelsMax = 0;
    for (const b of f.levels) levelsMax = Math.max(levelsMax, b & 63);
    const g = f.hello.grid, est = f.tick && f.tick.estimate;
    if (est) {
      const row = Math.floor((est.north_m - g.south_m) / g.cell_m);
      const col = Math.floor((est.east_m - g.west_m) / g.cell_m);
      if (row >= 0 && row < g.n_north && col >= 0 && col < g.n_east) {
        estimateLevel = f.levels[row * g.n_east + col] & 63;
      }
    }
  }
  return { mode: f.mode, tick: f.tick, end: f.end, frames: f.frames, peak: f.peak,
           levels_max: levelsMax, estimate_cell_level: estimateLevel, dropped: f.dropped };
}"""


def fail(message):
    print("dash_browser: " + message, file=sys.stderr)
    sys.exit(2)


def parse_viewport(text):
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        fail(f"--viewport wants WIDTHxHEIGHT, got {text!r}")
    if w < 100 or h < 100:
        fail(f"--viewport {text} is too small")
    return {"width": w, "height": h}


def wait_condition(text):
    if text in WAITS:
        return WAITS[text]
    if text.startswith("frames:"):
        try:
            n = int(text[len("frames:"):])
        except ValueError:
            fail(f"--wait frames:N wants a number, got {text!r}")
        return f"f => f.frames >= {n}"
    fail(f"--wait is located, replay or frames:N, not {text!r}")


def wait_for(page, condition, what, timeout_ms):
    """Waits until condition(window.foxhunt) holds; on a timeout says what the page last showed."""
    try:
        page.wait_for_function(f"() => window.foxhunt && ({condition})(window.foxhunt)", timeout=timeout_ms)
    except PlaywrightTimeout:
        try:
            seen = page.evaluate("() => window.foxhunt && { connected: window.foxhunt.connected, "
                                 "mode: window.foxhunt.mode, frames: window.foxhunt.frames, "
                                 "end: window.foxhunt.end, dropped: window.foxhunt.dropped }")
        except PlaywrightError as e:
            seen = f"(page unreadable: {e})"
        fail(f"timed out waiting for {what}; the page showed {json.dumps(seen)}")


def seek_slider(page, n, timeout_ms):
    """Moves the replay slider to tick n (an input event, as a drag makes) and waits for its frame."""
    max_tick = page.evaluate("() => Number(document.getElementById('slider').max)")
    if not 0 <= n <= max_tick:
        fail(f"--seek {n} is outside the replay's ticks 0..{max_tick}")
    want = page.evaluate(f"() => window.foxhunt.hello.ticks[{n}].tick")
    frames = page.evaluate("() => window.foxhunt.frames")
    page.evaluate(f"""() => {{
      const s = document.getElementById('slider');
      s.value = '{n}';
      s.dispatchEvent(new Event('input', {{ bubbles: true }}));
    }}""")
    wait_for(page, f"f => f.frames > {frames} && f.tick !== null && f.tick.tick === {want}",
             f"tick {n}'s frame after the seek", timeout_ms)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("url")
    ap.add_argument("--screenshot", required=True, help="PNG to write")
    ap.add_argument("--viewport", default="1280x800")
    ap.add_argument("--wait", default="located", help="located | frames:N | replay")
    ap.add_argument("--seek", type=int, default=None, help="replay: move the slider to tick N")
    ap.add_argument("--close-up", action="store_true", help="press the map's Close up button first")
    ap.add_argument("--timeout-s", type=float, default=120.0)
    ap.add_argument("--device-scale-factor", type=float, default=1.0, help="a phone's is 3")
    ap.add_argument("--chromium", default="/usr/bin/chromium", help="the Chromium binary")
    args = ap.parse_args()
    viewport = parse_viewport(args.viewport)
    condition = wait_condition(args.wait)
    if args.timeout_s <= 0:
        fail("--timeout-s must be positive")
    if not os.access(args.chromium, os.X_OK):
        fail(f"no Chromium at {args.chromium} (apt-get install chromium, or give --chromium PATH)")
    timeout_ms = args.timeout_s * 1000

    console_errors = []
    missing_tiles = 0

    def on_console(msg):
        nonlocal missing_tiles
        if msg.type != "error":
            return
        url = (msg.location or {}).get("url", "")
        if "/tiles/" in url and "Failed to load resource" in msg.text:
            missing_tiles += 1
            return
        console_errors.append(msg.text)

    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=args.chromium, headless=True, args=CHROMIUM_ARGS)
            try:
                page = browser.new_page(viewport=viewport, device_scale_factor=args.device_scale_factor)
                page.on("console", on_console)
                page.on("pageerror", lambda err: console_errors.append(f"page error: {err}"))
                page.goto(args.url, wait_until="load", timeout=timeout_ms)
                wait_for(page, condition, f"--wait {args.wait}", timeout_ms)
                if args.seek is not None:
                    if page.evaluate("() => window.foxhunt.mode") != "replay":
                        fail("--seek needs a page in replay mode")
                    seek_slider(page, args.seek, timeout_ms)
                if args.close_up:
                    page.click("#zoom")
                    # The button's label changes at once, the map on the next animation frame.
                    page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
                # Basemap tiles load on their own time: let them land (a tile that never answers
                # only costs the wait, the screenshot is still taken).
                try:
                    page.wait_for_function("() => window.foxhunt.tiles_pending === 0",
                                           timeout=min(timeout_ms, 15000))
                except PlaywrightTimeout:
                    print("dash_browser: basemap tiles still loading; screenshot taken anyway",
                          file=sys.stderr)
                # The state is read before the screenshot, so the two describe the same frame as far
                # as a live page allows (a new tick may land between them).
                state = page.evaluate(STATE_JS)
                estimate_text = page.text_content("#estimate-latlon")
                radius_text = page.text_content("#estimate-radius")
                page.screenshot(path=args.screenshot, full_page=True)
            finally:
                browser.close()
    except PlaywrightError as e:
        fail(f"browser failure: {e}")

    print(json.dumps({"estimate_text": estimate_text, "radius_text": radius_text, "state": state,
                      "console_errors": console_errors, "missing_tiles": missing_tiles}))


if __name__ == "__main__":
    main()
