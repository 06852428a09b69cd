"""Every error path of every CLI (`fleet`, `sitl`, `gcs`): one line on stderr naming the file, key or
argument, nothing on stdout, a non-zero exit and no traceback; the same command with `--debug`
shows the traceback. No live fleet: the "no fleet answers" paths point at the test's own Zenoh
port (`ports`), where nobody listens, so they fail fast. A case that wrongly starts something
starts it on the test's own instance block and GCS port ({inst}, {gcs}), never on PX4's defaults."""
import os
import signal
import subprocess
from pathlib import Path

import pytest

# The scenario every scenario-file case starts from (valid as it is; each case breaks one thing).
BASE_SCENARIO = """duration = 5.0
[trajectory]
kind = "ascending_circle"
radius = 2.0
turns = 1
start = [0.0, 0.0, 0.0]
"""


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """Files the cases name: {key: path}."""
    d = tmp_path_factory.mktemp("cli-errors")
    out = {"dir": d}

    def write(name, text):
        p = d / name
        p.write_text(text)
        out[name] = p

    write("ok.toml", BASE_SCENARIO)
    write("syntax.toml", "duration = 5.0\n[trajectory\nkind = 1\n")
    write("bad.mcap", "garbage\n")
    write("unknown_key.toml", BASE_SCENARIO + "wobble = 3\n")
    write("unknown_top.toml", "colour = 'red'\n" + BASE_SCENARIO)
    write("nan.toml", BASE_SCENARIO.replace("radius = 2.0", "radius = nan"))
    write("inf.toml", BASE_SCENARIO.replace("radius = 2.0", "radius = inf"))
    write("neg_radius.toml", BASE_SCENARIO.replace("radius = 2.0", "radius = -1.0"))
    write("neg_duration.toml", BASE_SCENARIO.replace("duration = 5.0", "duration = -5.0"))
    write("nan_duration.toml", BASE_SCENARIO.replace("duration = 5.0", "duration = nan"))
    write("type.toml", BASE_SCENARIO.replace("radius = 2.0", 'radius = "two"'))
    write("offset_nan.toml", BASE_SCENARIO + "[formation]\noffsets = [[1.0, nan, 0.0]]\n")
    write("param_range.toml", BASE_SCENARIO + "[vehicle.model]\nmass_kg = 1e9\n")
    # the operator limits of gcs offset / preset ([formation] keys): checked when the file loads
    for key, bad in FORMATION_LIMIT_CASES:
        write(f"{key}_{bad[0]}.toml", BASE_SCENARIO + f"[formation]\n{key} = {bad[1]}\n")
    write("afile", "not a directory\n")
    write("v_key.toml", "[model]\nmass_kgg = 1.0\n")
    write("v_table.toml", "[bogus]\nx = 1\n")
    write("v_range.toml", "[model]\nmass_kg = 500.0\n")
    write("v_nan.toml", "[model]\nmass_kg = nan\n")
    write("v_syntax.toml", "[model\nmass_kg = 1.0\n")
    (d / "empty").mkdir()
    out["empty"] = d / "empty"
    (d / "badjson").mkdir()
    (d / "badjson" / "fleet.json").write_text("{not json")
    out["badjson"] = d / "badjson"
    out["missing"] = d / "no-such-dir"
    out["missing.toml"] = d / "no-such.toml"
    out["missing.key"] = d / "no-such.key"
    out["detach_logs"] = d / "detach-logs"
    return out


@pytest.fixture
def names(files, ports):
    """The files, and this test's endpoint ({ep}: its own Zenoh port, nobody listens), first instance
    ({inst}, {vid}) and GCS port ({gcs})."""
    return {**files, "ep": ports.router, "inst": ports.instance(0), "vid": ports.vid(0), "gcs": ports.gcs_port}


def run_cli(argv, env, timeout=60):
    """Run a console script in its own process group; a command that hangs (it started something
    it should have refused) is killed, group and all, and reported."""
    p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                         stdin=subprocess.DEVNULL, start_new_session=True)
    try:
        out, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGTERM)             # a fleet manager lands and stops its children
        try:
            out, err = p.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            out, err = p.communicate()
        raise AssertionError(f"{' '.join(argv)} did not exit within {timeout} s (it should have refused at once); "
                             f"stdout {out[-500:]!r} stderr {err[-500:]!r}")
    return p.returncode, out, err


def expand(args, files):
    """Each "{name}" in an argument becomes that file's path (or the endpoint, instance, port)."""
    out = []
    for a in map(str, args):
        for k, v in files.items():
            a = a.replace("{" + k + "}", str(v))
        out.append(a)
    return out


# [formation] limits with a bad value: (key, (file tag, TOML value, what the one line must quote))
FORMATION_LIMIT_CASES = [
    ("max_offset_m", ("negative", "-1.0", "-1.0")), ("max_offset_m", ("text", '"far"', "'far'")),
    ("max_offset_m", ("nan", "nan", "nan")), ("max_offset_m", ("bool", "true", "True")),
    ("min_separation_m", ("negative", "-0.5", "-0.5")), ("min_separation_m", ("text", '"close"', "'close'")),
    ("min_separation_m", ("inf", "inf", "inf")), ("min_separation_m", ("zero", "0.0", "0.0")),
]

# (id, argv, words the one line must contain, exit code or None for any non-zero, words it must not contain)
E = "{ep}"
NO_FLEET = ("no fleet answers", "fleet up")
UP = ["--first-instance", "{inst}", "--gcs-port", "{gcs}", "--router", E]     # fleet up, on the test's own ports
SITL = ["--gcs-port", "{gcs}", "--zenoh", "none"]                     # sitl, likewise
CASES = [
    # -- fleet sim ---------------------------------------------------------------------------------
    ("sim-unknown-scenario", ["fleet", "sim", "--scenario", "nope"], ("'nope'",), None, ()),
    ("sim-no-scenario", ["fleet", "sim", "--law", "stt"], ("--scenario",), None, ()),
    ("sim-bad-law", ["fleet", "sim", "--scenario", "paper-6pi-10s", "--law", "lqr"], ("--law", "'lqr'"), None, ()),
    ("sim-bad-toml", ["fleet", "sim", "--scenario", "{syntax.toml}"], ("{syntax.toml}", "TOML"), 2, ()),
    ("sim-unknown-key", ["fleet", "sim", "--scenario", "{unknown_key.toml}"],
     ("{unknown_key.toml}.trajectory.wobble", "unknown key"), 2, ()),
    ("sim-unknown-top-key", ["fleet", "sim", "--scenario", "{unknown_top.toml}"],
     ("{unknown_top.toml}.colour", "unknown key"), 2, ()),
    ("sim-nan", ["fleet", "sim", "--scenario", "{nan.toml}"], ("{nan.toml}.trajectory.radius", "nan"), 2, ()),
    ("sim-inf", ["fleet", "sim", "--scenario", "{inf.toml}"], ("{inf.toml}.trajectory.radius", "inf"), 2, ()),
    ("sim-negative-radius", ["fleet", "sim", "--scenario", "{neg_radius.toml}"],
     ("{neg_radius.toml}.trajectory.radius", "-1.0"), 2, ()),
    ("sim-negative-duration", ["fleet", "sim", "--scenario", "{neg_duration.toml}"],
     ("{neg_duration.toml}.duration", "-5.0"), 2, ()),
    ("sim-nan-duration", ["fleet", "sim", "--scenario", "{nan_duration.toml}"],
     ("{nan_duration.toml}.duration", "nan"), 2, ()),
    ("sim-wrong-type", ["fleet", "sim", "--scenario", "{type.toml}"], ("{type.toml}.trajectory.radius", "'two'"), 2, ()),
    ("sim-nan-offset", ["fleet", "sim", "--scenario", "{offset_nan.toml}"],
     ("{offset_nan.toml}.formation.offsets[0][1]",), 2, ()),
    ("sim-param-out-of-range", ["fleet", "sim", "--scenario", "{param_range.toml}"],
     ("{param_range.toml}.vehicle.model.mass_kg",), 2, ()),
    ("sim-scenario-is-a-dir", ["fleet", "sim", "--scenario", "{empty}"], ("{empty}",), 2, ()),
    ("sim-missing-file", ["fleet", "sim", "--scenario", "{missing.toml}"], ("no-such",), 2, ()),
    ("sim-out-is-a-file", ["fleet", "sim", "--scenario", "{ok.toml}", "--out", "{afile}"], ("--out", "{afile}"), 2, ()),
    *[(f"sim-formation-{key}-{tag}", ["fleet", "sim", "--scenario", f"{{{key}_{tag}.toml}}"],
       (f"{{{key}_{tag}.toml}}.formation.{key}", quoted), 2, ())
      for key, (tag, _, quoted) in FORMATION_LIMIT_CASES],
    # -- fleet bench batch --------------------------------------------------------------------------
    ("bench-drones-0", ["fleet", "bench", "batch", "--drones", "0"], ("--drones", "0"), 2, ()),
    ("bench-drones-x", ["fleet", "bench", "batch", "--drones", "x"], ("--drones", "'x'"), 2, ()),
    ("bench-drones-list-with-0", ["fleet", "bench", "batch", "--drones", "10,0"], ("--drones",), 2, ()),
    ("bench-seconds-negative", ["fleet", "bench", "batch", "--seconds", "-1"], ("--seconds", "-1"), 2, ()),
    ("bench-bad-engine", ["fleet", "bench", "batch", "--engine", "warp"], ("--engine", "'warp'"), 2, ()),
    ("bench-threads-0", ["fleet", "bench", "batch", "--threads", "0"], ("--threads", "0"), 2, ()),
    ("bench-no-kind", ["fleet", "bench"], ("bench",), 2, ()),
    # -- fleet up (each on the test's unused router port and instances: a refusal must come before any start)
    ("up-drones-0", ["fleet", "up", "--drones", "0", *UP], ("--drones", "0"), 2, ()),
    ("up-drones-x", ["fleet", "up", "--drones", "x", *UP], ("--drones", "'x'"), 2, ()),
    ("up-duration-negative", ["fleet", "up", "--duration", "-1", *UP], ("--duration", "-1"), 2, ()),
    ("up-rate-5", ["fleet", "up", "--rate", "5", *UP], ("--rate", "5"), 2, ()),
    ("up-link-bad", ["fleet", "up", "--link", "dds", *UP], ("--link", "'dds'"), 2, ()),
    ("up-bad-scenario", ["fleet", "up", "--scenario", "nope", *UP], ("--scenario", "'nope'"), 2, ()),
    ("up-bad-scenario-file", ["fleet", "up", "--scenario", "{neg_radius.toml}", *UP],
     ("{neg_radius.toml}.trajectory.radius",), 2, ()),
    ("up-bad-max-offset", ["fleet", "up", "--scenario", "{max_offset_m_negative.toml}", *UP],
     ("{max_offset_m_negative.toml}.formation.max_offset_m", "-1.0"), 2, ()),
    ("up-bad-min-separation", ["fleet", "up", "--scenario", "{min_separation_m_text.toml}", *UP],
     ("{min_separation_m_text.toml}.formation.min_separation_m", "'close'"), 2, ()),
    ("up-vehicles-per-sitl-0", ["fleet", "up", "--vehicles-per-sitl", "0", *UP],
     ("--vehicles-per-sitl", "0"), 2, ()),
    ("up-agent-processes-negative", ["fleet", "up", "--agent-processes", "-1", *UP],
     ("--agent-processes", "'-1'"), 2, ()),
    ("up-agent-processes-x", ["fleet", "up", "--agent-processes", "x", *UP], ("--agent-processes", "'x'"), 2, ()),
    ("up-detach-vehicles-per-sitl-0", ["fleet", "up", "--detach", "--vehicles-per-sitl", "0", *UP,
                                       "--log-dir", "{detach_logs}"], ("--vehicles-per-sitl",), None, ()),
    # -- fleet report / status / down / agent --------------------------------------------------------
    ("report-missing-dir", ["fleet", "report", "{missing}"], ("{missing}",), 2, ()),
    ("report-no-fleet-json", ["fleet", "report", "{empty}"], ("{empty}", "fleet.json"), 2, ()),
    ("report-bad-fleet-json", ["fleet", "report", "{badjson}"], ("{badjson}", "fleet.json"), 2, ()),
    ("report-not-a-dir", ["fleet", "report", "{afile}"], ("{afile}",), 2, ()),
    ("report-mcap-missing", ["fleet", "report", "{empty}", "--mcap"], ("{empty}", "fleet.mcap"), 2, ()),
    ("report-mcap-not-mcap", ["fleet", "report", "{bad.mcap}", "--mcap"], ("bad.mcap", "not a readable MCAP"), 2, ()),
    ("report-out-is-a-file", ["fleet", "report", "{empty}", "--out", "{afile}"], ("--out",), 2, ()),
    ("status-no-fleet", ["fleet", "status", "--zenoh", E], (E,) + NO_FLEET, None, ()),
    ("status-json-no-fleet", ["fleet", "status", "--json", "--zenoh", E], (E,) + NO_FLEET, None, ()),
    ("down-no-fleet", ["fleet", "down", "--zenoh", E], (E,) + NO_FLEET, None, ()),
    ("resume-no-fleet", ["fleet", "resume", "--zenoh", E], (E, "resume"), None, ()),
    ("agent-unreachable-router", ["fleet", "agent", "--vehicle", "{inst}", "--zenoh", E], (E, "router"), None, ()),
    ("agent-vehicle-x", ["fleet", "agent", "--vehicle", "x"], ("--vehicle", "'x'"), 2, ()),
    ("agent-vehicle-twice", ["fleet", "agent", "--vehicle", "3,4,3"], ("--vehicle", "'3,4,3'"), 2, ()),
    ("agent-vehicle-negative", ["fleet", "agent", "--vehicle", "3,-1"], ("--vehicle", "'3,-1'"), 2, ()),
    ("agent-no-vehicle", ["fleet", "agent", "--zenoh", E], ("--vehicle",), 2, ()),
    ("fleet-unknown-command", ["fleet", "fly"], ("'fly'",), 2, ()),
    # -- sitl (the test's instance and GCS port, no Zenoh: a case that wrongly starts binds nothing anyone uses)
    ("sitl-instance-negative", ["sitl", "--instance", "-1", *SITL], ("--instance", "-1"), 2, ()),
    ("sitl-instance-too-big", ["sitl", "--instance", "254", *SITL], ("--instance", "254"), 2, ()),
    ("sitl-instance-x", ["sitl", "--instance", "x", *SITL], ("--instance", "'x'"), 2, ()),
    ("sitl-count-0", ["sitl", "--instance", "{inst}", "--count", "0", *SITL], ("--count",), 2, ()),
    ("sitl-spawn-2-numbers", ["sitl", "--instance", "{inst}", "--spawn", "1,2", *SITL],
     ("--spawn", "'1,2'"), 2, ()),
    ("sitl-spawn-nan", ["sitl", "--instance", "{inst}", "--spawn", "1,nan,0", *SITL], ("--spawn",), 2, ()),
    ("sitl-spawn-count-mismatch", ["sitl", "--instance", "{inst}", "--count", "3", "--spawn", "0,0,0",
                                   "--spawn", "1,1,0", *SITL], ("--spawn",), 2, ()),
    ("sitl-config-missing", ["sitl", "--instance", "{inst}", "--config", "{missing.toml}", *SITL],
     ("{missing.toml}",), 2, ()),
    ("sitl-config-bad-key", ["sitl", "--instance", "{inst}", "--config", "{v_key.toml}", *SITL],
     ("{v_key.toml}.model.mass_kgg", "unknown key"), 2, ()),
    ("sitl-config-bad-table", ["sitl", "--instance", "{inst}", "--config", "{v_table.toml}", *SITL],
     ("{v_table.toml}.bogus",), 2, ()),
    ("sitl-config-out-of-range", ["sitl", "--instance", "{inst}", "--config", "{v_range.toml}", *SITL],
     ("{v_range.toml}.model.mass_kg", "500"), 2, ()),
    ("sitl-config-nan", ["sitl", "--instance", "{inst}", "--config", "{v_nan.toml}", *SITL],
     ("{v_nan.toml}.model.mass_kg", "nan"), 2, ()),
    ("sitl-config-bad-toml", ["sitl", "--instance", "{inst}", "--config", "{v_syntax.toml}", *SITL],
     ("{v_syntax.toml}", "TOML"), 2, ()),
    ("sitl-signing-key-missing", ["sitl", "--instance", "{inst}", "--signing-key", "{missing.key}", *SITL],
     ("{missing.key}",), 2, ()),
    ("sitl-speed-0", ["sitl", "--instance", "{inst}", "--speed", "0", *SITL], ("--speed", "0"), 2, ()),
    ("sitl-rate-10", ["sitl", "--instance", "{inst}", "--rate", "10", *SITL], ("--rate", "10"), 2, ()),
    ("sitl-home-lat-100", ["sitl", "--instance", "{inst}", "--home", "100,0,0", *SITL],
     ("--home", "100,0,0"), 2, ()),
    ("sitl-home-2-numbers", ["sitl", "--instance", "{inst}", "--home", "47,8", *SITL], ("--home",), 2, ()),
    ("sitl-unknown-option", ["sitl", "--warp", "9"], ("--warp",), 2, ()),
    # -- gcs, no fleet: every subcommand says how to start one, exit 3 (README) ----------------------
    ("gcs-status", ["gcs", "status", "--zenoh", E], (E,) + NO_FLEET, 3, ()),
    ("gcs-status-json", ["gcs", "status", "--json", "--zenoh", E], (E,) + NO_FLEET, 3, ()),
    ("gcs-status-watch", ["gcs", "status", "--watch", "--zenoh", E], (E,) + NO_FLEET, 3, ()),
    ("gcs-offset-get", ["gcs", "offset", "get", "--zenoh", E], (E,) + NO_FLEET, 3, ()),
    ("gcs-offset-get-1", ["gcs", "offset", "get", "1", "--zenoh", E], (E,) + NO_FLEET, 3, ()),
    ("gcs-offset-set", ["gcs", "offset", "set", "1", "1", "1", "0.5", "--zenoh", E], (E,) + NO_FLEET, 3, ()),
    ("gcs-formation-show", ["gcs", "formation", "show", "--zenoh", E], (E,) + NO_FLEET, 3, ()),
    ("gcs-formation-preset", ["gcs", "formation", "preset", "line", "--zenoh", E], (E,) + NO_FLEET, 3, ()),
    ("gcs-wind-pulse", ["gcs", "wind", "pulse", "all", "--force", "1,1,0", "--duration", "1", "--zenoh", E],
     (E,) + NO_FLEET, 3, ()),
    ("gcs-wind-set", ["gcs", "wind", "set", "all", "--velocity", "1,0,0", "--zenoh", E], (E,) + NO_FLEET, 3, ()),
    ("gcs-wind-clear", ["gcs", "wind", "clear", "--zenoh", E], (E,) + NO_FLEET, 3, ()),
    ("gcs-trajectory-circle", ["gcs", "trajectory", "circle", "--radius", "2", "--period", "10", "--zenoh", E],
     (E,) + NO_FLEET, 3, ()),
    ("gcs-trajectory-hover", ["gcs", "trajectory", "hover", "--zenoh", E], (E,) + NO_FLEET, 3, ()),
    ("gcs-trajectory-goto", ["gcs", "trajectory", "goto", "1", "1", "3", "--zenoh", E], (E,) + NO_FLEET, 3, ()),
    ("gcs-leader-get", ["gcs", "leader", "get", "--zenoh", E], (E,) + NO_FLEET, 3, ()),
    ("gcs-leader-set", ["gcs", "leader", "set", "1", "--zenoh", E], (E,) + NO_FLEET, 3, ()),
    *[(f"gcs-{c}-all", ["gcs", c, "--zenoh", E], (E,) + NO_FLEET, 3, ())
      for c in ("arm", "disarm", "takeoff", "land", "hold")],
    # a named vehicle goes over MAVLink (UDP 18570+I): the test's own first instance has nobody there
    *[(f"gcs-{c}-own-instance", ["gcs", c, "{vid}", "--zenoh", E], ("fleet up",), 3, ())
      for c in ("arm", "hold")],
    # -- gcs, bad arguments: named before any fleet is looked for -------------------------------------
    *[(f"gcs-bad-vehicle-{'-'.join(a[:2])}", ["gcs", *a, "--zenoh", E], ("VEHICLE", "'uavx'"), 2, ("no fleet",))
      for a in (["offset", "get", "uavx"], ["offset", "set", "uavx", "1", "1", "1"],
                ["wind", "pulse", "uavx", "--force", "1,1,0", "--duration", "1"],
                ["wind", "set", "uavx", "--velocity", "1,0,0"], ["wind", "clear", "uavx"],
                ["leader", "set", "uavx"], ["arm", "uavx"], ["land", "uavx"], ["hold", "uavx"])],
    ("gcs-leader-set-no-vehicle", ["gcs", "leader", "set", "--zenoh", E], ("VEHICLE",), 2, ("no fleet",)),
    ("gcs-offset-set-2-numbers", ["gcs", "offset", "set", "1", "1", "1", "--zenoh", E], ("offset",), 2, ("no fleet",)),
    ("gcs-offset-set-no-numbers", ["gcs", "offset", "set", "1", "--zenoh", E], ("offset",), 2, ("no fleet",)),
    ("gcs-offset-set-nan", ["gcs", "offset", "set", "1", "nan", "0", "0", "--zenoh", E], ("offset", "finite"), 2,
     ("no fleet",)),
    ("gcs-offset-set-x", ["gcs", "offset", "set", "1", "x", "0", "0", "--zenoh", E], ("invalid float value", "'x'"),
     2, ("no fleet",)),
    ("gcs-offset-set-duration-0", ["gcs", "offset", "set", "1", "1", "1", "0.5", "--duration", "0", "--zenoh", E],
     ("--duration",), 2, ("no fleet",)),
    ("gcs-offset-bad-action", ["gcs", "offset", "move", "--zenoh", E], ("'move'",), 2, ("no fleet",)),
    ("gcs-wind-pulse-force-2-numbers", ["gcs", "wind", "pulse", "all", "--force", "1,2", "--duration", "1",
                                        "--zenoh", E], ("--force", "'1,2'"), 2, ("no fleet",)),
    ("gcs-wind-pulse-no-duration", ["gcs", "wind", "pulse", "all", "--force", "1,1,0", "--zenoh", E],
     ("--duration",), 2, ("no fleet",)),
    ("gcs-wind-pulse-duration-nan", ["gcs", "wind", "pulse", "all", "--force", "1,1,0", "--duration", "nan",
                                     "--zenoh", E], ("--duration",), 2, ("no fleet",)),
    ("gcs-wind-set-velocity-2-numbers", ["gcs", "wind", "set", "all", "--velocity", "1,2", "--zenoh", E],
     ("--velocity",), 2, ("no fleet",)),
    ("gcs-wind-set-no-velocity", ["gcs", "wind", "set", "all", "--zenoh", E], ("--velocity",), 2, ("no fleet",)),
    ("gcs-formation-preset-unknown", ["gcs", "formation", "preset", "blob", "--zenoh", E], ("'blob'",), 2,
     ("no fleet",)),
    ("gcs-formation-preset-spacing-negative", ["gcs", "formation", "preset", "line", "--spacing", "-1",
                                               "--zenoh", E], ("--spacing",), 2, ("no fleet",)),
    ("gcs-trajectory-goto-2-numbers", ["gcs", "trajectory", "goto", "1", "2", "--zenoh", E], ("X Y Z",), 2,
     ("no fleet",)),
    ("gcs-trajectory-circle-radius-0", ["gcs", "trajectory", "circle", "--radius", "0", "--zenoh", E],
     ("--radius",), 2, ("no fleet",)),
    ("gcs-unknown-command", ["gcs", "fly", "--zenoh", E], ("'fly'",), 2, ()),
    # -- gcs goto|orbit|rtl|mission start|pause: one vehicle, named or the manager's leader -----------
    *[(f"gcs-{'-'.join(a[:2])}-no-leader", ["gcs", *a, "--zenoh", E],
       (f"gcs {' '.join(a[:2]) if a[0] == 'mission' else a[0]}: no vehicle named and no fleet manager answered on",
        E, "uav<I>"), 3, ())
      for a in (["goto", "47.39,8.54,500"], ["orbit", "47.39,8.54,500", "--radius", "3"], ["rtl"],
                ["mission", "start"], ["mission", "pause"], ["mission", "download"])],
    ("gcs-rtl-own-instance", ["gcs", "rtl", "{vid}", "--zenoh", E], ("gcs rtl: {vid} did not answer",), 3, ()),
    ("gcs-goto-latitude-95", ["gcs", "goto", "1", "95,8,500", "--zenoh", E],
     ("gcs goto: LAT,LON,ALT: latitude 95 outside",), 2, ("no fleet",)),
    ("gcs-goto-2-numbers", ["gcs", "goto", "-33.9,151.2", "--zenoh", E], ("gcs goto: LAT,LON,ALT", "'-33.9,151.2'"),
     2, ("no fleet",)),
    ("gcs-goto-all", ["gcs", "goto", "all", "47,8,500", "--zenoh", E], ("VEHICLE", "not all"), 2, ("no fleet",)),
    ("gcs-orbit-no-radius", ["gcs", "orbit", "1", "47,8,500", "--zenoh", E], ("--radius",), 2, ("no fleet",)),
    ("gcs-orbit-radius-nan", ["gcs", "orbit", "1", "47,8,500", "--radius", "nan", "--zenoh", E],
     ("gcs orbit: --radius",), 2, ("no fleet",)),
    ("gcs-mission-start-bad-vehicle", ["gcs", "mission", "start", "uavx", "--zenoh", E], ("VEHICLE", "'uavx'"), 2,
     ("no fleet",)),
]


@pytest.mark.parametrize("argv,needles,code,forbidden", [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_error_is_one_line_naming_the_culprit_then_a_traceback_with_debug(cli_env, names, argv, needles, code,
                                                                          forbidden):
    args = expand(argv, names)
    needles, forbidden = expand(needles, names), expand(forbidden, names)
    rc, out, err = run_cli(args, cli_env)
    shown = f"$ {' '.join(args)}\nexit {rc}\nstdout: {out!r}\nstderr: {err!r}"
    assert rc != 0, shown
    if code is not None:
        assert rc == code, shown
    assert "Traceback" not in err, shown
    lines = err.strip().splitlines()
    assert len(lines) == 1, shown
    line = lines[0]
    assert line.startswith(f"{Path(args[0]).name}: "), shown      # "fleet: error: ..." etc.
    assert "internal error" not in line, shown                   # a bug, not a refusal
    for word in needles:
        assert word in line, f"{word!r} not named\n{shown}"
    for word in forbidden:
        assert word not in line, f"{word!r} in the message\n{shown}"
    assert out.strip() == "", shown                              # the one line is all there is

    rc, out, err = run_cli(args + ["--debug"], cli_env)
    shown = f"$ {' '.join(args)} --debug\nexit {rc}\nstdout: {out!r}\nstderr: {err!r}"
    assert rc != 0, shown
    assert "Traceback (most recent call last)" in err, shown
