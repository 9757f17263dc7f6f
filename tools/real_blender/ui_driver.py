"""The clicked UI test: drive real Blender on Xvfb with xdotool and check every click.

Runs inside the sid root with its python3 + numpy (not inside Blender).  It starts Xvfb
(1600x900x24, display number chosen by Xvfb) and Blender with ``ui_startup.py``, then:

1. asks Blender (``geometry``) for the sidebar region's rectangle, the UI scale and
   the theme colours;
2. finds the sidebar's category tabs on a screenshot: the tab strip is the columns at
   the region's outer edge painted in the tab colours, each tab a run of rows in it;
   clicks tabs (last first: add-on tabs follow Blender's own) until Blender reports
   ``active_panel_category == "Pain"`` (Python can read but not set it);
3. finds the panel's buttons the same way (rows painted in the button colour), and
   identifies each by hovering it and pressing Ctrl+C: Blender copies the
   hovered button's Python command (``bpy.ops.painanim.load_samples()``) to its
   clipboard, which the startup script reads back.  A button is thus known by the
   operator it runs, not by a label or a pixel position;
4. clicks "Load samples", waits until Blender reports an armature with animation,
   finds the buttons again (the panel may change), clicks "Bake" and waits until the
   active armature has NLA tracks named "PainAnim: ...".  An exception raised inside
   Blender after a click fails the step at once, with its traceback;
5. saves full screenshots and crops of the sidebar before and after each click, plus
   ``found_<screenshot>`` with the found tab and buttons outlined, and ``ui_result.json``.

Exit status 0 only if every step had its effect.  With ``--expect-failure`` (the
negative control, Blender started with ``PAINANIM_UI_BREAK``) the meaning is inverted:
exit 0 only if the Bake click was caught having no effect.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

SCREEN = (1600, 900)


class StepFailed(Exception):
    pass


def log(msg):
    print(f"[ui-driver {time.strftime('%H:%M:%S')}] {msg}", flush=True)


# --------------------------------------------------------------------------- processes

class Session:
    """Xvfb + Blender, the exchange folder, xdotool and screenshots."""

    def __init__(self, args):
        self.args = args
        self.exchange = Path(args.exchange)
        self.shots = Path(args.shots)
        self.seq = 0
        self.xvfb = self.blender = None
        self.display = None
        self.win = None  # (x, y, w, h) of Blender's X window on the root

    # -- start/stop
    def start(self):
        if self.exchange.exists():
            shutil.rmtree(self.exchange)
        self.exchange.mkdir(parents=True)
        self.shots.mkdir(parents=True, exist_ok=True)
        r, w = os.pipe()
        self.xvfb = subprocess.Popen(
            ["Xvfb", "-displayfd", str(w), "-screen", "0", f"{SCREEN[0]}x{SCREEN[1]}x24",
             "-nolisten", "tcp", "-noreset"],
            pass_fds=(w,), stdout=open(self.exchange / "xvfb.log", "w"), stderr=subprocess.STDOUT)
        os.close(w)
        num = b""
        deadline = time.time() + 30
        while not num.endswith(b"\n"):
            if time.time() > deadline or self.xvfb.poll() is not None:
                raise StepFailed(f"Xvfb did not start: {(self.exchange / 'xvfb.log').read_text()[-2000:]}")
            chunk = os.read(r, 16)
            if not chunk:
                break
            num += chunk
        os.close(r)
        self.display = ":" + num.decode().strip()
        log(f"Xvfb on display {self.display}")
        env = dict(os.environ, DISPLAY=self.display, PAINANIM_UI_DIR=str(self.exchange))
        if self.args.break_ops:
            env["PAINANIM_UI_BREAK"] = self.args.break_ops
        self.env = env
        cmd = [self.args.blender, "--window-geometry", "0", "0", str(SCREEN[0]), str(SCREEN[1]),
               "--python", self.args.startup]
        self.blender_log = open(self.exchange / "blender.log", "w")
        self.blender = subprocess.Popen(cmd, env=env, stdout=self.blender_log, stderr=subprocess.STDOUT)
        log("Blender started: " + " ".join(cmd))

    def stop(self):
        if self.blender is not None and self.blender.poll() is None:
            try:
                self.request("quit", timeout=5)
                self.blender.wait(timeout=15)
            except Exception:
                pass
        for p in (self.blender, self.xvfb):
            if p is not None and p.poll() is None:
                p.terminate()
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()

    # -- Blender requests
    def _alive(self):
        if self.blender.poll() is not None:
            raise StepFailed(f"Blender exited with {self.blender.returncode}; log tail:\n{self.blender_tail()}")

    def blender_tail(self, n=3000):
        try:
            return (self.exchange / "blender.log").read_text(errors="replace")[-n:]
        except OSError:
            return ""

    def wait_ready(self, timeout=120):
        path = self.exchange / "ready.json"
        deadline = time.time() + timeout
        while not path.exists():
            self._alive()
            if time.time() > deadline:
                raise StepFailed(f"Blender's startup script did not report ready in {timeout} s; "
                                 f"log tail:\n{self.blender_tail()}")
            time.sleep(0.2)
        ready = json.loads(path.read_text())
        if not ready.get("ok"):
            raise StepFailed(f"startup script: {ready.get('error')}")
        return ready

    def request(self, op, timeout=20, **kw):
        self.seq += 1
        name = f"{self.seq:06d}.json"
        tmp = self.exchange / f"tmp-{name}"
        tmp.write_text(json.dumps(dict(op=op, **kw)))
        os.replace(tmp, self.exchange / f"cmd-{name}")
        resp = self.exchange / f"resp-{name}"
        deadline = time.time() + timeout
        while not resp.exists():
            if op != "quit":
                self._alive()
            if time.time() > deadline:
                raise StepFailed(f"Blender did not answer {op!r} in {timeout} s (is its main loop blocked?)")
            time.sleep(0.05)
        data = json.loads(resp.read_text())
        resp.unlink()
        if not data.get("ok"):
            raise StepFailed(f"Blender failed request {op!r}: {data.get('error')}\n{data.get('traceback', '')}")
        return data["result"]

    # -- X
    def x(self, *args):
        subprocess.run(["xdotool", *map(str, args)], env=self.env, check=True, capture_output=True, timeout=20)

    def find_window(self):
        out = subprocess.run(["xdotool", "search", "--classname", "blender"], env=self.env,
                             capture_output=True, text=True, timeout=20).stdout.split()
        best = None
        for wid in out:
            g = subprocess.run(["xdotool", "getwindowgeometry", "--shell", wid], env=self.env,
                               capture_output=True, text=True, timeout=20).stdout
            d = dict(line.split("=", 1) for line in g.split() if "=" in line)
            rect = tuple(int(d[k]) for k in ("X", "Y", "WIDTH", "HEIGHT"))
            if best is None or rect[2] * rect[3] > best[2] * best[3]:
                best = rect
        if best is None:
            raise StepFailed("no Blender window on the X display")
        self.win = best
        return best

    def move(self, x, y, settle=0.15):
        self.x("mousemove", int(x), int(y))
        time.sleep(settle)

    def click(self, x, y):
        self.move(x, y, settle=0.25)  # hover first: Blender activates a button on motion
        self.x("click", "1")

    def grab(self, name=None):
        """Screenshot of the root window as an (H, W, 3) uint8 array; saved as PNG if named."""
        xwd = subprocess.run(["xwd", "-root", "-silent"], env=self.env, capture_output=True, check=True,
                             timeout=30).stdout
        ppm = subprocess.run(["convert", "xwd:-", "-depth", "8", "ppm:-"], input=xwd, capture_output=True,
                             check=True, timeout=30).stdout
        img = _parse_ppm(ppm)
        if name:
            subprocess.run(["convert", "xwd:-", str(self.shots / name)], input=xwd, check=True, timeout=30)
        return img

    def crop(self, src, dst, rect):
        x0, y0, x1, y1 = map(int, rect)
        subprocess.run(["convert", str(self.shots / src), "-crop", f"{x1 - x0}x{y1 - y0}+{x0}+{y0}", "+repage",
                        str(self.shots / dst)], check=True, timeout=30)


def _parse_ppm(data):
    # P6: magic, width, height, maxval separated by whitespace; "#" starts a comment line.
    parts = []
    i = 0
    while len(parts) < 4:
        while data[i:i + 1].isspace():
            i += 1
        if data[i:i + 1] == b"#":
            i = data.index(b"\n", i) + 1
            continue
        j = i
        while not data[j:j + 1].isspace():
            j += 1
        parts.append(data[i:j])
        i = j
    i += 1
    if parts[0] != b"P6" or parts[3] != b"255":
        raise StepFailed(f"unexpected screenshot format {parts}")
    w, h = int(parts[1]), int(parts[2])
    return np.frombuffer(data, dtype=np.uint8, count=w * h * 3, offset=i).reshape(h, w, 3)


# --------------------------------------------------------------------------- geometry

def screen_rect(win, region):
    """Blender region (origin bottom-left of the window) -> (x0, y0, x1, y1) on the X root."""
    wx, wy, _ww, wh = win
    x0 = wx + region["x"]
    y0 = wy + wh - (region["y"] + region["height"])
    return (x0, y0, x0 + region["width"], y0 + region["height"])


def _match(img, rgba, tol):
    c = np.array([round(v * 255) for v in rgba[:3]], dtype=int)
    return np.all(np.abs(img.astype(int) - c) <= tol, axis=-1)


def _runs(mask, min_len=1, max_gap=0):
    """(start, stop) of True runs in a 1-D mask; gaps of max_gap or fewer Falses are bridged."""
    runs = []
    start = None
    gap = 0
    for i, v in enumerate(mask):
        if v:
            if start is None:
                start = i
            gap = 0
            last = i
        elif start is not None:
            gap += 1
            if gap > max_gap:
                runs.append((start, last + 1))
                start = None
                gap = 0
    if start is not None:
        runs.append((start, last + 1))
    return [r for r in runs if r[1] - r[0] >= min_len]


def find_tabs(img, rect, geo, tol=5):
    """The sidebar's category tabs on a screenshot: [(x0, y0, x1, y1), ...] top to bottom.

    The strip is at the region's outer edge (right for a right-aligned sidebar), at most
    two widget units wide; its columns are the ones mostly painted in the tab colours.
    """
    x0, y0, x1, y1 = rect
    wu = geo["widget_unit"]
    tab = geo["theme"]["wcol_tab"]
    right = geo["sidebar"]["alignment"] != "LEFT"
    sx0, sx1 = (x1 - 2 * wu, x1) if right else (x0, x0 + 2 * wu)
    sub = img[y0:y1, sx0:sx1]
    m = _match(sub, tab["inner"], tol) | _match(sub, tab["inner_sel"], tol)
    col_frac = m.mean(axis=0)
    cols = np.nonzero(col_frac > 0.15)[0]
    if cols.size == 0:
        return [], None
    cx0, cx1 = int(sx0 + cols.min()), int(sx0 + cols.max() + 1)
    strip = (cx0, y0, cx1, y1)
    mid = m[:, cols.min():cols.max() + 1]
    row_frac = mid.mean(axis=1)
    runs = _runs(row_frac > 0.3, min_len=max(8, wu // 2), max_gap=2)
    tabs = [(cx0, int(y0 + a), cx1, int(y0 + b)) for a, b in runs]
    return tabs, strip


def find_button_bands(img, rect, geo, strip, tol=5):
    """Rows of the sidebar painted in the button colour: [(x0, y0, x1, y1), ...]."""
    x0, y0, x1, y1 = rect
    if strip is not None:
        if strip[0] > x0 + (x1 - x0) // 2:
            x1 = strip[0]
        else:
            x0 = strip[2]
    sub = img[y0:y1, x0:x1]
    th = geo["theme"]
    m = _match(sub, th["wcol_tool"]["inner"], tol) | _match(sub, th["wcol_regular"]["inner"], tol)
    row_frac = m.mean(axis=1)
    wu = geo["widget_unit"]
    bands = []
    for a, b in _runs(row_frac > 0.25, min_len=max(6, wu // 3), max_gap=0):
        cols = np.nonzero(m[a:b].mean(axis=0) > 0.5)[0]
        if cols.size:
            bands.append((int(x0 + cols.min()), int(y0 + a), int(x0 + cols.max() + 1), int(y0 + b)))
    return bands


# --------------------------------------------------------------------------- the test

class UITest:
    LOAD = "painanim.load_samples"
    BAKE = "painanim.bake_pain"
    IMPORT = "painanim.import_bvh"

    def __init__(self, s: Session, args):
        self.s = s
        self.args = args
        self.result = {"steps": [], "passed": False, "failure": None, "expect_failure": args.expect_failure}

    def step(self, name, **info):
        log(f"{name}: {json.dumps(info, default=str)[:400]}")
        self.result["steps"].append(dict(name=name, **info))

    def geometry(self):
        geo = self.s.request("geometry")
        if not geo.get("sidebar") or geo["sidebar"]["width"] <= 1:
            raise StepFailed(f"the 3D View sidebar is not open: {geo.get('regions')}")
        rect = screen_rect(self.s.win, geo["sidebar"])
        return geo, rect

    def neutral_mouse(self, geo):
        # Park the pointer over the 3D View, away from the sidebar, so no button is highlighted.
        a = geo["area"]
        wx, wy, _ww, wh = self.s.win
        self.s.move(wx + a["x"] + a["width"] // 4, wy + wh - a["y"] - a["height"] // 3, settle=0.3)

    # -- tab
    def open_pain_tab(self):
        geo, rect = self.geometry()
        self.neutral_mouse(geo)
        img = self.s.grab("00_start.png")
        tabs, strip = find_tabs(img, rect, geo)
        self.step("tabs found on screenshot", sidebar=rect, strip=strip, tabs=tabs,
                  active_before=geo["sidebar"]["active_panel_category"])
        if not tabs:
            raise StepFailed(f"no category tabs found in the sidebar {rect} (theme tab colours "
                             f"{geo['theme']['wcol_tab']['inner']} / {geo['theme']['wcol_tab']['inner_sel']})")
        if geo["sidebar"]["active_panel_category"] == "Pain":
            raise StepFailed("the Pain tab is already active before any click; the click would prove nothing")
        seen = {}
        for t in reversed(tabs):
            cx, cy = (t[0] + t[2]) / 2, (t[1] + t[3]) / 2
            self.s.click(cx, cy)
            time.sleep(0.3)
            cat = self.geometry()[0]["sidebar"]["active_panel_category"]
            seen[cat] = t
            log(f"clicked tab at ({cx:.0f}, {cy:.0f}) -> active category {cat!r}")
            if cat == "Pain":
                self.result["pain_tab"] = t
                self.result["tabs"] = {k: list(v) for k, v in seen.items()}
                self.step("Pain tab clicked", rect=t, categories_probed=list(seen))
                return t
        raise StepFailed(f"no tab switched the sidebar to 'Pain'; tabs clicked gave {list(seen)}")

    # -- buttons
    def probe(self, x, y, retries=1):
        """Which operator does the button at (x, y) run?  None if it is not an operator button.

        Blender copies a hovered operator button's Python command on Ctrl+C.  A busy
        Blender may not have taken the hover yet, so an empty answer is asked again
        once with a longer wait.
        """
        settle = 0.2
        for attempt in range(retries + 1):
            self.s.move(x, y, settle=settle)
            self.s.request("clipboard_clear")
            self.s.x("key", "--clearmodifiers", "ctrl+c")
            time.sleep(0.15 + attempt * 0.3)
            text = self.s.request("clipboard")["clipboard"]
            m = re.match(r"bpy\.ops\.(\w+\.\w+)\(", text or "")
            if m:
                return m.group(1)
            settle = 0.6
        return None

    def find_buttons(self, shot, wanted):
        geo, rect = self.geometry()
        if geo["sidebar"]["active_panel_category"] != "Pain":
            raise StepFailed(f"the sidebar shows {geo['sidebar']['active_panel_category']!r}, not 'Pain'")
        self.neutral_mouse(geo)
        img = self.s.grab(shot)
        _tabs, strip = find_tabs(img, rect, geo)
        bands = find_button_bands(img, rect, geo, strip)
        found = {}
        probes = []
        for b in bands:
            cy = (b[1] + b[3]) / 2
            for fx in (0.5, 0.25, 0.75):
                cx = b[0] + fx * (b[2] - b[0])
                op = self.probe(cx, cy)
                probes.append((round(cx), round(cy), op))
                if op and op not in found:
                    found[op] = {"rect": b, "click": (round(cx), round(cy)), "shot": shot}
                if all(w in found for w in wanted):
                    break
                if op and fx == 0.5 and (b[2] - b[0]) < 0.6 * (rect[2] - rect[0]):
                    break  # a narrow band is one button
            if all(w in found for w in wanted):
                break
        if not all(w in found for w in wanted):
            # Fallback: the colours did not give the buttons away; hover down the panel's middle.
            wu = geo["widget_unit"]
            x1 = strip[0] if strip and strip[0] > rect[0] else rect[2]
            cx = (rect[0] + x1) / 2
            y = rect[1] + wu / 2
            while y < rect[3] and not all(w in found for w in wanted):
                op = self.probe(cx, y, retries=0)
                probes.append((round(cx), round(y), op))
                if op and op not in found:
                    found[op] = {"rect": (round(cx) - 2, round(y) - 2, round(cx) + 2, round(y) + 2),
                                 "click": (round(cx), round(y)), "shot": shot, "fallback": True}
                y += 0.8 * wu  # buttons are one widget unit tall: none is stepped over
        self.neutral_mouse(geo)
        self.step(f"buttons identified ({shot})", bands=bands, found=found, probes=probes)
        missing = [w for w in wanted if w not in found]
        if missing:
            raise StepFailed(f"no button in the Pain panel runs {missing}; hovering + Ctrl+C "
                             f"found {sorted(found)} (bands {bands})")
        self.result.setdefault("buttons", {}).update({k: v for k, v in found.items()})
        return found, rect

    # -- effects
    def wait_for(self, what, op, pred, before, timeout):
        """Wait until ``pred(state)`` holds and ``op`` has finished; fail on any new exception.

        ``before`` is the state just before the click.  An operator with the REGISTER
        option that finishes is added to the window manager's history, so for those the
        click must also have added one entry (a CANCELLED run adds none).
        """
        mod, name = op.split(".")
        idname = f"{mod.upper()}_OT_{name}"
        n_exc = len(before["exceptions"])
        registers = before["painanim_operators"].get(op, {}).get("register", False)
        n_hist = before["history"].count(idname)
        deadline = time.time() + timeout
        st = None
        settled = None
        while time.time() < deadline:
            st = self.s.request("state")
            new = st["exceptions"][n_exc:]
            if new:
                raise StepFailed(f"{what}: Blender raised {new[-1]['type']}: {new[-1]['message']}\n"
                                 f"{new[-1]['traceback']}")
            finished = (not registers) or st["history"].count(idname) > n_hist
            if pred(st) and finished:
                if settled is None:
                    settled = time.time()  # look once more: an exception may follow the first effect
                elif time.time() - settled > 0.5:
                    return st
            time.sleep(0.3)
        raise StepFailed(f"{what}: no effect within {timeout} s (operator {op} "
                         f"{'finished' if st and st['history'].count(idname) > n_hist else 'did not finish'}); "
                         f"Blender's state: {json.dumps(st, default=str)[:1500]}")

    @staticmethod
    def armatures_with_animation(st):
        return [o for o in st["objects"] if o["type"] == "ARMATURE" and
                (o.get("action") or o.get("nla_tracks"))]

    @staticmethod
    def pain_tracks(st):
        return {o["name"]: [t["name"] for t in o.get("nla_tracks", []) if t["name"].startswith("PainAnim: ")]
                for o in st["objects"] if o["type"] == "ARMATURE"}

    def run(self):
        s = self.s
        s.start()
        ready = s.wait_ready()
        s.find_window()
        self.result["geometry"] = ready["geometry"]
        self.result["x_window"] = s.win
        self.result["broken"] = ready.get("broken")
        if self.args.break_ops and not ready.get("broken"):
            raise StepFailed(f"asked to break {self.args.break_ops} but the startup script could not")
        self.step("Blender ready", window=s.win, blender=ready["geometry"]["blender"],
                  ui_scale=ready["geometry"]["ui_scale"], widget_unit=ready["geometry"]["widget_unit"])

        st0 = s.request("state")
        if st0["armatures"]:
            raise StepFailed(f"armatures before any click: {st0['armatures']}; Load samples could not be judged")

        self.open_pain_tab()
        found, rect = self.find_buttons("01_pain_tab.png", [self.LOAD])
        s.crop("01_pain_tab.png", "panel_before.png", rect)
        self.result["sidebar_rect"] = rect

        before = s.request("state")
        s.click(*found[self.LOAD]["click"])
        st = self.wait_for("Load samples", self.LOAD, lambda st: self.armatures_with_animation(st), before,
                           self.args.load_timeout)
        self.step("Load samples had its effect", armatures=[o["name"] for o in self.armatures_with_animation(st)],
                  active=st["active"], actions=st["actions"])
        if any(self.pain_tracks(st).values()):
            raise StepFailed(f"PainAnim tracks exist before Bake was clicked: {self.pain_tracks(st)}")
        time.sleep(0.5)

        found, rect = self.find_buttons("02_after_load_samples.png", [self.BAKE])
        s.crop("02_after_load_samples.png", "panel_after_load.png", rect)
        before = s.request("state")
        s.click(*found[self.BAKE]["click"])
        st = self.wait_for("Bake", self.BAKE, lambda st: any(self.pain_tracks(st).values()), before,
                           self.args.bake_timeout)
        self.step("Bake had its effect", tracks=self.pain_tracks(st))
        time.sleep(0.5)
        geo, rect = self.geometry()
        self.neutral_mouse(geo)
        s.grab("03_after_bake.png")
        s.crop("03_after_bake.png", "panel_after_bake.png", rect)
        self.import_opens_the_file_browser()
        self.metarig_bake()

    def metarig_bake(self):
        """An artist's own rig: Rigify's human meta-rig with the samples imported onto it
        (Target: Active Armature; the importer's own file browser was clicked above), then
        Bake clicked in the panel: PainAnim tracks on the meta-rig, nothing raised."""
        s = self.s
        rig = s.request("metarig", timeout=240)
        self.step("Meta-rig added and the samples imported onto it", **rig)
        time.sleep(0.5)
        found, rect = self.find_buttons("06_metarig_before_bake.png", [self.BAKE])
        before = s.request("state")
        s.click(*found[self.BAKE]["click"])
        st = self.wait_for("Bake (meta-rig)", self.BAKE, lambda st: bool(self.pain_tracks(st).get(rig["object"])),
                           before, self.args.bake_timeout)
        self.step("Bake on the meta-rig had its effect", tracks=self.pain_tracks(st)[rig["object"]])
        time.sleep(0.5)
        geo, rect = self.geometry()
        self.neutral_mouse(geo)
        s.grab("07_metarig_after_bake.png")
        s.crop("07_metarig_after_bake.png", "panel_metarig_after_bake.png", rect)

    def import_opens_the_file_browser(self):
        """Import BVH (no file chosen yet) opens Blender's file browser; Escape closes it
        and nothing is imported."""
        s = self.s
        found, _ = self.find_buttons("04_before_import.png", [self.IMPORT])
        before = s.request("state")
        if before["file_browsers"]:
            raise StepFailed(f"a file browser is open before Import was clicked ({before['file_browsers']})")
        s.click(*found[self.IMPORT]["click"])
        deadline = time.time() + 20
        st = before
        while time.time() < deadline and not st["file_browsers"]:
            time.sleep(0.3)
            st = s.request("state")
        if not st["file_browsers"]:
            raise StepFailed("Import BVH: no file browser opened within 20 s")
        time.sleep(0.5)
        s.grab("05_import_file_browser.png")
        s.x("key", "Escape")
        deadline = time.time() + 20
        while time.time() < deadline and st["file_browsers"]:
            time.sleep(0.3)
            st = s.request("state")
        if st["file_browsers"]:
            raise StepFailed("Import BVH: Escape did not close the file browser")
        if st["objects"] != before["objects"] or st["actions"] != before["actions"]:
            raise StepFailed("Import BVH cancelled in the file browser changed the scene")
        new = st["exceptions"][len(before["exceptions"]):]
        if new:
            raise StepFailed(f"Import BVH: Blender raised {new[-1]['type']}: {new[-1]['message']}")
        self.step("Import BVH opened the file browser; Escape closed it, nothing imported")

    def finish(self):
        s = self.s
        try:
            geo, rect = self.geometry()
            self.neutral_mouse(geo)
            s.grab("99_final.png")
            s.crop("99_final.png", "panel_final.png", rect)
            self.result["final_state"] = s.request("state")
        except Exception as exc:  # keep whatever we have; the failure is already recorded
            log(f"final screenshot failed: {exc}")
        self.annotate()

    def annotate(self):
        """found_<shot>.png: the Pain tab (red), each button identified on that screenshot
        (green) and the point clicked (yellow)."""
        found = self.result.get("buttons", {})
        for shot in sorted({b.get("shot") for b in found.values()} | {"01_pain_tab.png"}):
            src = self.s.shots / shot
            if not shot or not src.exists():
                continue
            draws = []
            if self.result.get("pain_tab") and shot == "01_pain_tab.png":
                draws += ["-stroke", "red", "-draw", "rectangle %d,%d %d,%d" % tuple(self.result["pain_tab"])]
            for b in found.values():
                if b.get("shot") != shot:
                    continue
                draws += ["-stroke", "lime", "-draw", "rectangle %d,%d %d,%d" % tuple(b["rect"])]
                draws += ["-stroke", "yellow", "-draw",
                          "circle %d,%d %d,%d" % (*b["click"], b["click"][0] + 3, b["click"][1])]
            subprocess.run(["convert", str(src), "-fill", "none", "-strokewidth", "2", *draws,
                            str(self.s.shots / f"found_{shot}")], check=False, timeout=30)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--blender", default="blender")
    ap.add_argument("--startup", required=True, help="path of ui_startup.py")
    ap.add_argument("--exchange", required=True, help="folder for the request/response files")
    ap.add_argument("--shots", required=True, help="folder for screenshots and ui_result.json")
    ap.add_argument("--break-ops", default="", help="operators whose execute must raise (negative control)")
    ap.add_argument("--expect-failure", action="store_true",
                    help="pass only if the test catches the broken Bake button")
    ap.add_argument("--load-timeout", type=float, default=60)
    ap.add_argument("--bake-timeout", type=float, default=120)
    args = ap.parse_args(argv)

    s = Session(args)
    t = UITest(s, args)
    t0 = time.time()
    try:
        t.run()
        t.result["passed"] = True
    except StepFailed as exc:
        t.result["failure"] = str(exc)
    except Exception as exc:
        t.result["failure"] = f"driver error: {type(exc).__name__}: {exc}"
    finally:
        try:
            t.finish()
        finally:
            s.stop()
            for name in ("blender.log", "xvfb.log"):
                if (s.exchange / name).exists():
                    shutil.copy(s.exchange / name, s.shots / name)
    t.result["seconds"] = round(time.time() - t0, 1)
    (s.shots / "ui_result.json").write_text(json.dumps(t.result, indent=1, default=str))

    if args.expect_failure:
        caught = (not t.result["passed"] and t.result["failure"] and
                  any(st["name"] == "Load samples had its effect" for st in t.result["steps"]) and
                  t.result["failure"].startswith("Bake:"))
        if caught:
            log(f"negative control OK: the broken Bake button was caught: {t.result['failure'].splitlines()[0]}")
            return 0
        log("negative control FAILED: " + ("the click test passed although Bake was broken"
                                           if t.result["passed"] else f"it failed elsewhere: {t.result['failure']}"))
        return 1
    if t.result["passed"]:
        log(f"UI click test passed in {t.result['seconds']} s")
        return 0
    log(f"UI click test FAILED: {t.result['failure']}")
    return 1


if __name__ == "__main__":
    sys.exit(main())
