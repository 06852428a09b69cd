"""`gcs view` in headless Chromium (playwright): the page loads with the network otherwise closed,
lists every vehicle with its mode and formation error, renders the scene, and survives a vehicle
killed and the fleet stopped (it says so and keeps updating); a replay of the recorded run and of a
written log with its slider and play/pause; bad arguments as one line, exit 2.

Chromium may reach nothing but the view's own http://127.0.0.1:PORT (and inline data:/blob: URLs):
every other request is aborted and recorded, and the tests assert none was made, so the page
works offline, from viser's wheel. The browser tests skip with one line when playwright or
/usr/bin/chromium is missing (CI installs both). GCS_VIEW_SCREENSHOT=PATH saves the live test's
mid-flight screenshot there (the README's docs/img/gcs-view.png).

The view's port is the test's own GCS port number, on TCP (the vehicles use it on UDP).
"""
from __future__ import annotations

import csv
import io
import json
import math
import os
import re
import signal
import socket
import subprocess
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from flightlink.logs import CSV_COLUMNS
from harness import fleet_status
from waiting import WAIT_S

# a browser's software WebGL takes a core and more while a page is open: the host to itself
pytestmark = pytest.mark.exclusive

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run"]
PAGE_S = 60.0               # first load of an 800 kB client with software WebGL on a loaded 2-core host

try:
    from playwright.sync_api import sync_playwright
except ImportError:         # the `test` extra is not installed
    sync_playwright = None



def needs_browser(test):
    """Skipped, with one line saying what to install, without playwright or Chromium."""
    test = pytest.mark.skipif(not CHROMIUM.exists(), reason=f"no Chromium at {CHROMIUM} (apt-get install chromium)")(test)
    return pytest.mark.skipif(sync_playwright is None,
                              reason="playwright is not installed (pip install -e '.[test]')")(test)


def wait_for_url(proc, timeout: float = WAIT_S) -> str:
    """The page's address from `gcs view`'s first line."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        m = re.search(r"gcs view: (http://127\.0\.0\.1:\d+)", proc.output())
        if m:
            return m.group(1)
        assert proc.p.poll() is None, f"gcs view exited {proc.p.returncode}: {proc.output()}"
        time.sleep(0.2)
    raise AssertionError(f"gcs view printed no address within {timeout:g} s: {proc.output()}")


@contextmanager
def offline_page(url: str, viewport=(1400, 850)):
    """(page, external): a page of `url` in headless Chromium; `external` lists every request it
    tried to make anywhere else (all refused)."""
    external: list[str] = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        try:
            page = browser.new_page(viewport={"width": viewport[0], "height": viewport[1]})

            def route(r):
                if r.request.url.startswith((url, url.replace("http://", "ws://"), "data:", "blob:")):
                    r.continue_()
                else:
                    external.append(r.request.url)
                    r.abort()
            page.route("**/*", route)
            page.goto(url, timeout=PAGE_S * 1000)
            page.wait_for_selector("#vehicles", timeout=PAGE_S * 1000)
            yield page, external
        finally:
            browser.close()


def rows(page) -> dict[str, dict]:
    """The vehicle table: vid -> {role, mode, error_mm, status} (mode is the phase in a replay)."""
    cells = page.eval_on_selector_all("#vehicles tbody tr",
                                      "rs => rs.map(r => Array.from(r.cells).map(c => c.textContent))")
    return {r[0]: dict(zip(("role", "mode", "error_mm", "status"), r[1:])) for r in cells}


def banner(page) -> str:
    return page.inner_text("#banner")


def clock(page) -> str:
    return page.inner_text("#clock")


def update_number(page) -> int:
    m = re.search(r"update (\d+)", clock(page))
    assert m, clock(page)
    return int(m.group(1))


def wait_page(page, what: str, cond, timeout: float = WAIT_S):
    """Poll the page until cond(page) is truthy; an AssertionError with the page's text after timeout."""
    end = time.monotonic() + timeout
    while True:
        try:
            got = cond(page)
        except Exception:          # the element is being replaced by an update: look again
            got = None
        if got:
            return got
        if time.monotonic() > end:
            raise AssertionError(f"{what}: not within {timeout:g} s; banner {banner(page)!r}, "
                                 f"table {rows(page)}, clock {clock(page)!r}")
        time.sleep(0.3)


def canvas_pixels(page) -> np.ndarray:
    """The 3-D canvas (the largest one on the page) as an RGB array."""
    from PIL import Image
    canvases = page.locator("canvas")
    boxes = [canvases.nth(i).bounding_box() or {"width": 0, "height": 0} for i in range(canvases.count())]
    biggest = max(range(len(boxes)), key=lambda i: boxes[i]["width"] * boxes[i]["height"])
    # The page clipped to the canvas, not the element's screenshot: the same pixels, without the
    # element screenshot's wait for two animation frames alike, which a live scene rendered in
    # software WebGL on a loaded host stretches to 6-10 s a picture (2.6-2.8 s this way).
    png = page.screenshot(clip=boxes[biggest])
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)


def has_color(pixels: np.ndarray, rgb, tol: int = 45) -> int:
    """How many pixels are within tol of rgb on every channel."""
    return int(np.all(np.abs(pixels - np.array(rgb)) <= tol, axis=-1).sum())


def cyan(pixels: np.ndarray) -> int:
    """How many pixels have the wind arrows' cyan hue (gcs/view/scene.py WIND_COLOR, as lit: ~(97, 194, 206)):
    no vehicle colour, axis, grid line or panel button has it."""
    r, g, b = pixels[..., 0], pixels[..., 1], pixels[..., 2]
    return int(((g > 150) & (b > 150) & (r < g - 60) & (np.abs(g - b) < 40)).sum())


def assert_rendered(page, color) -> np.ndarray:
    """The canvas is not uniform and shows `color` (a vehicle's body, rotors or trail)."""
    def drawn(p):
        px = canvas_pixels(p)
        return [px] if px.std() > 5 and has_color(px, color) else None
    px = wait_page(page, f"a rendered scene showing {color}", drawn)[0]
    assert len(np.unique(px.reshape(-1, 3), axis=0)) > 50, "the canvas is nearly uniform"
    return px


def dismiss_notifications(page) -> None:
    """Close viser's 'software WebGL' notice (it would cover the scene in a screenshot)."""
    page.eval_on_selector_all(".mantine-Notification-closeButton", "bs => bs.forEach(b => b.click())")
    wait_page(page, "the notices closed", lambda p: p.locator(".mantine-Notification-root").count() == 0, 10)


LEADER_ORANGE = (230, 120, 20)        # gcs/view/scene.py LEADER_COLOR: its body, rotors and trail


def write_log(logdir: Path, seconds: float = 20.0, stop_uav2_at: float = 12.0) -> None:
    """A `fleet up --log-dir` directory as the agents write it (flightlink/logs.py): uav0 leads on a
    2 m circle, uav1 and uav2 follow 1 mm out of their slots; uav2's log stops at stop_uav2_at."""
    logdir.mkdir(exist_ok=True)
    offsets = {"uav0": (0.0, 0.0, 0.0), "uav1": (1.0, 1.0, 0.2), "uav2": (-1.0, -1.0, 0.4)}
    (logdir / "fleet.json").write_text(json.dumps({"scenario": "written", "leader": "uav0", "dt_s": 0.001,
                                                   "followers": {v: list(d) for v, d in offsets.items() if v != "uav0"}}))
    for vid, d in offsets.items():
        with (logdir / f"{vid}.csv").open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(CSV_COLUMNS)
            for k in range(int((stop_uav2_at if vid == "uav2" else seconds) * 50)):
                t = k / 50
                lead = (2 * math.cos(0.6 * t), 2 * math.sin(0.6 * t), 2.4)
                x, y, z = (p - o for p, o in zip(lead, d))
                row = dict.fromkeys(CSV_COLUMNS, 0.0)
                row.update(wall_s=1000 + t, sim_s=t, mission_t_s=t, phase="fly", x=x, y=y, z=z, phi=0.1,
                           psi=0.6 * t + 1.6, ref_x=x, ref_y=y, ref_z=z, ex=0.001, dx=d[0], dy=d[1], dz=d[2],
                           role="leader" if vid == "uav0" else "follower")
                w.writerow([row[c] for c in CSV_COLUMNS])


def free_tcp_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def replay_t(page) -> float:
    return float(re.search(r"replay t ([\d.]+) s", clock(page)).group(1))


@needs_browser
def test_live_view_lists_renders_and_survives_a_lost_vehicle_and_a_stopped_fleet(cli_env, detached_fleet, spawn, tmp_path):
    """GIVEN a 3-drone fleet flying live-circle and `gcs view` on its router, in headless Chromium
    THEN the page lists every vehicle (OFFBOARD, a follower's error in mm), says the fleet flies and
    renders the scene, with a wind arrow while a wind blows; WHEN a follower's sitl is killed THEN
    its row and the banner say it is lost while the page keeps updating; WHEN the fleet is stopped
    THEN the banner says so and the page still updates; and the view replays the run it watched."""
    ep = detached_fleet()
    ports = detached_fleet.ports
    vids = [ports.vid(k) for k in range(3)]
    view = spawn("gcs", "view", "--port", ports.gcs_port, "--zenoh", ep, name="gcs-view")
    url = wait_for_url(view)
    with offline_page(url) as (page, external):
        wait_page(page, "every vehicle listed, OFFBOARD, the followers' errors in mm", lambda p: (lambda r: r if (
            set(r) == set(vids) and all(r[v]["mode"] == "OFFBOARD" and r[v]["status"] == "ok" for v in vids)
            and r[vids[0]]["role"] == "leader" and r[vids[0]]["error_mm"] == "-"
            and all(re.fullmatch(r"\d+\.\d", r[v]["error_mm"]) for v in vids[1:])) else None)(rows(p)))
        assert banner(page).startswith("fleet: flying"), banner(page)
        wait_page(page, "the leader's mission line (none stored)",             # no --mission: the leader's
                  lambda p: mission_line(p) == f"{vids[0]} mission: none stored")
        before = assert_rendered(page, LEADER_ORANGE)
        time.sleep(1.5)                                  # the fleet flies ~1.3 m/s: the picture moves
        assert np.abs(canvas_pixels(page) - before).sum() > 0, "the scene did not change while the fleet flew"
        if os.environ.get("GCS_VIEW_SCREENSHOT"):
            time.sleep(8)                                # long trails for the README's picture
            wait_page(page, "a settled formation to picture", lambda p: all(  # not a host stall's transient
                float(rows(p)[v]["error_mm"]) < 5 for v in vids[1:]), 90)
            dismiss_notifications(page)
            time.sleep(1)
            page.screenshot(path=os.environ["GCS_VIEW_SCREENSHOT"])
        calm = cyan(canvas_pixels(page))                 # a few anti-aliased edges at most
        assert calm < 30, f"{calm} wind-arrow pixels with no wind"
        r = subprocess.run(["gcs", "wind", "set", vids[1], "--velocity", "2,0,0", "--zenoh", ep], capture_output=True,
                           text=True, env=cli_env, timeout=60)
        assert r.returncode == 0, r.stdout + r.stderr
        wait_page(page, "a wind arrow at the follower", lambda p: cyan(canvas_pixels(p)) > calm + 100)
        r = subprocess.run(["gcs", "wind", "clear", "--zenoh", ep], capture_output=True, text=True, env=cli_env,
                           timeout=60)
        assert r.returncode == 0, r.stdout + r.stderr
        wait_page(page, "no wind arrow once cleared", lambda p: cyan(canvas_pixels(p)) < calm + 30)

        doc = fleet_status(cli_env, ep)
        victim = vids[2]
        os.kill(next(p["pid"] for p in doc["processes"] if p["role"] == "sitl" and p["vehicle"] == victim),
                signal.SIGKILL)
        wait_page(page, f"{victim} lost in its row and in the banner", lambda p: (
            rows(p)[victim]["status"].startswith("lost (no state for")
            and f"{victim}: lost (no state for" in banner(p)))
        assert all(rows(page)[v]["status"] == "ok" for v in vids[:2]), rows(page)
        n = update_number(page)
        wait_page(page, "the page updating after the loss", lambda p: update_number(p) > n + 5)

        r = subprocess.run(["fleet", "down", "--zenoh", ep], capture_output=True, text=True, env=cli_env, timeout=90)
        assert r.returncode == 0, r.stdout + r.stderr
        wait_page(page, "the banner saying the fleet stopped",
                  lambda p: banner(p).startswith("fleet stopped (no manager status for"), timeout=90)
        n = update_number(page)
        wait_page(page, "the page updating after the fleet stopped", lambda p: update_number(p) > n + 5)
        assert view.p.poll() is None, view.output()
        assert external == [], f"the page tried to reach the outside: {external[:5]}"
    code, out = view.stop(), Path(view.log_path).read_text()
    assert code == 0 and "Traceback" not in out, f"exit {code}: {out}"       # SIGTERM: a clean stop

    replay = spawn("gcs", "view", "--replay", tmp_path, "--port", ports.gcs_port, name="gcs-replay")
    with offline_page(wait_for_url(replay)) as (page, external):
        page.get_by_role("slider").first.press("End")          # a vehicle is listed from its first logged row on
        wait_page(page, f"every recorded vehicle, {victim}'s log ending before the others'", lambda p: (
            set(rows(p)) == set(vids) and rows(p)[victim]["status"].startswith("lost (no state for")
            and all(rows(p)[v]["status"] == "ok" for v in vids[:2])))
        assert external == [], external[:5]


@needs_browser
def test_replay_has_a_time_slider_and_play_pause(spawn, tmp_path):
    """GIVEN a recorded log dir WHEN `gcs view --replay` serves it THEN the page lists its vehicles
    and renders them; Play advances the time and Pause stops it; the slider scrubs, and at a time
    after uav2's log ended uav2 is shown lost while the others fly."""
    write_log(tmp_path / "run")
    view = spawn("gcs", "view", "--replay", tmp_path / "run", "--port", free_tcp_port(), name="gcs-replay")
    with offline_page(wait_for_url(view)) as (page, external):
        table = wait_page(page, "the logged vehicles", lambda p: (lambda r: r if set(r) == {"uav0", "uav1", "uav2"}
                                                                  else None)(rows(p)))
        assert table["uav0"]["role"] == "leader" and table["uav1"] == {
            "role": "follower", "mode": "fly", "error_mm": "1.0", "status": "ok"}, table
        assert banner(page).startswith("replay run (written): t 0.0 / 20.0 s"), banner(page)
        assert_rendered(page, LEADER_ORANGE)
        page.get_by_role("button", name="Play").click()
        wait_page(page, "playing advances the time", lambda p: replay_t(p) >= 1.0)
        page.get_by_role("button", name="Pause").click()
        paused = wait_page(page, "paused", lambda p: "paused" in banner(p) and replay_t(p))
        time.sleep(1.0)
        assert replay_t(page) == paused, "the time moved while paused"
        page.get_by_role("slider").first.press("End")
        wait_page(page, "uav2 lost after its log ended", lambda p: rows(p)["uav2"]["status"].startswith(
            "lost (no state for 8.0 s)") and rows(p)["uav0"]["status"] == "ok")
        assert "t 20.0 / 20.0 s" in banner(page) and "uav2: lost (no state for 8.0 s)" in banner(page), banner(page)
        assert external == [], external[:5]


MISSION_AMBER, CURRENT_VIOLET = (240, 170, 0), (110, 0, 230)    # gcs/view/mission_draw.py: path, current item
PLAN = Path(__file__).resolve().parents[2] / "configs" / "missions" / "example.plan"


def mission_line(page) -> str:
    return page.inner_text("#mission")


@needs_browser
def test_live_view_draws_a_vehicles_mission_fence_and_current_item(vehicle, cli_env, spawn, ports):
    """GIVEN a vehicle storing configs/missions/example.plan WHEN `gcs view --mission` names it
    (no fleet: nothing on the Zenoh port) THEN the page says and draws its five points, the path,
    the fence and the current item (the takeoff); WHEN MISSION_SET_CURRENT 3 THEN the page's current
    item is the square's second corner. GCS_VIEW_MISSION_SCREENSHOT=PATH saves the picture."""
    from flightlink import mission_client as mt
    inst, _, _ = vehicle()
    vid = f"uav{inst}"
    r = subprocess.run(["gcs", "mission", "upload", vid, str(PLAN)], capture_output=True, text=True, env=cli_env,
                       timeout=90)
    assert r.returncode == 0, r.stdout + r.stderr
    view = spawn("gcs", "view", "--mission", vid, "--port", free_tcp_port(), "--zenoh", ports.router,
                 name="gcs-view")
    with offline_page(wait_for_url(view)) as (page, external):
        wait_page(page, "the mission's line", lambda p: mission_line(p) == (
            f"{vid} mission: 5 waypoints, current 1 of 5 (item 0); fence: 1 polygons, 1 circles"))
        assert_rendered(page, MISSION_AMBER)
        wait_page(page, "the current item drawn", lambda p: has_color(canvas_pixels(p), CURRENT_VIOLET) > 20)
        link = mt.MissionLink(inst)
        try:
            wait_page(page, "the current item at seq 3", lambda p: link.send(
                link.mav.mission_set_current_encode(link.sysid, 1, 3)) or "current 3 of 5 (item 3)" in mission_line(p))
        finally:
            link.close()
        if os.environ.get("GCS_VIEW_MISSION_SCREENSHOT"):
            dismiss_notifications(page)
            time.sleep(1)
            page.screenshot(path=os.environ["GCS_VIEW_MISSION_SCREENSHOT"])
        assert "no router" in banner(page) and external == [], (banner(page), external[:5])
    code = view.stop()
    assert code == 0, view.output()


def run_view(env, *args, timeout=30):
    return subprocess.run(["gcs", "view", *map(str, args)], capture_output=True, text=True, env=env, timeout=timeout)


def one_line(r, needle):
    assert r.returncode == 2, f"exit {r.returncode}: {r.stdout}{r.stderr}"
    assert needle in r.stderr and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_bad_arguments_are_one_line_naming_the_argument(cli_env, tmp_path):
    """A missing LOGDIR, a directory that is no log, a bad or busy port: one line, exit 2."""
    one_line(run_view(cli_env, "--replay", tmp_path / "nowhere"), "--replay")
    one_line(run_view(cli_env, "--replay", tmp_path), "fleet.json: no such file")
    for bad in ("0", "70000", "http"):
        one_line(run_view(cli_env, "--port", bad), "--port")
    one_line(run_view(cli_env, "--mission", "plane"), "--mission: expected an instance number or uav<I>, got 'plane'")
    one_line(run_view(cli_env, "--mission", "1", "--replay", tmp_path), "--mission: a live view's option")
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        one_line(run_view(cli_env, "--port", port, "--zenoh", "tcp/127.0.0.1:1"), f"--port: 127.0.0.1:{port} is in use")
