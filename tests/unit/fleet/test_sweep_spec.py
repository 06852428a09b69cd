"""Sweep specs: points as the spec says, reproducible from the seed, and every bad input one line."""
import pytest

from fleet.sweep.spec import load_spec, points
from fleet.sweep.tasks import SCALAR_BATCH, make_tasks, worst
from flightcore.errors import ConfigError

pytestmark = pytest.mark.unit


def spec_file(tmp_path, text, name="sweep.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


GRID = '''base = "paper-6pi-10s"
laws = ["stt", "saa"]
seed = 7
[grid]
"trajectory.radius" = [1.0, 2.0, 3.0]
"trajectory.turns" = [2, 3]
[random]
samples = 4
"gains.k3" = { uniform = [0.5, 3.0] }
"vehicle.attitude.k7" = { choice = [4.0, 6.0] }
'''


def test_every_grid_cell_gets_the_random_samples_in_the_order_written(tmp_path):
    spec = load_spec(spec_file(tmp_path, GRID))
    pts = points(spec)
    assert len(pts) == 3 * 2 * 4 and [p.index for p in pts] == list(range(24))
    assert spec.keys == ["trajectory.radius", "trajectory.turns", "gains.k3", "vehicle.attitude.k7"]
    assert [(p.params["trajectory.radius"], p.params["trajectory.turns"]) for p in pts[::4]] == \
        [(1.0, 2), (1.0, 3), (2.0, 2), (2.0, 3), (3.0, 2), (3.0, 3)]
    for p in pts:                              # the values reach the scenario that flies
        assert p.scenario.trajectory.radius_m == p.params["trajectory.radius"]
        assert p.scenario.trajectory.period_s == pytest.approx(10.0 / p.params["trajectory.turns"])
        assert p.scenario.gains.k3 == p.params["gains.k3"] and 0.5 <= p.params["gains.k3"] <= 3.0
        assert p.scenario.attitude.k7 == p.params["vehicle.attitude.k7"] in (4.0, 6.0)
        assert p.scenario.gains.k4 == 1.5      # untouched keys keep the base's values


def test_the_same_seed_gives_the_same_points_and_another_seed_others(tmp_path):
    a = [p.params for p in points(load_spec(spec_file(tmp_path, GRID)))]
    b = [p.params for p in points(load_spec(spec_file(tmp_path, GRID, "again.toml")))]
    c = [p.params for p in points(load_spec(spec_file(tmp_path, GRID.replace("seed = 7", "seed = 8"), "c.toml")))]
    assert a == b and a != c


def test_array_entries_are_addressed_by_index(tmp_path):
    text = '''base = "paper-disturbance"
laws = ["stt"]
[grid]
"disturbance.0.force" = [[10.0, 0.0, 0.0], [20.0, 20.0, 0.0]]
"formation.offsets.1" = [[-2.0, -1.0, 0.4]]
'''
    pts = points(load_spec(spec_file(tmp_path, text)))
    assert [p.scenario.disturbances[0].force_n for p in pts] == [(10.0, 0.0, 0.0), (20.0, 20.0, 0.0)]
    assert all(p.scenario.offsets == ((1.0, 1.0, 0.2), (-2.0, -1.0, 0.4)) for p in pts)


def test_a_period_key_replaces_the_bases_turns(tmp_path):
    pts = points(load_spec(spec_file(tmp_path, 'base = "paper-6pi-10s"\n[grid]\n"trajectory.period" = [4.0]\n')))
    assert pts[0].scenario.trajectory.period_s == 4.0


@pytest.mark.parametrize("text,needle", [
    ('laws = ["stt"]\n[grid]\n"trajectory.radius" = [1.0]\n', "sweep.toml.base: missing"),
    ('base = "paper-6pi-10s"\n', "nothing to vary"),
    ('base = "nope"\n[grid]\n"trajectory.radius" = [1.0]\n', "no scenario named 'nope'"),
    ('base = "paper-6pi-10s"\nlaws = ["stt", "lqr"]\n[grid]\n"trajectory.radius" = [1.0]\n', "sweep.toml.laws"),
    ('base = "paper-6pi-10s"\nspeed = 1\n[grid]\n"trajectory.radius" = [1.0]\n', "sweep.toml.speed: unknown key"),
    ('base = "paper-6pi-10s"\n[grid]\n"trajectory.radius" = []\n', 'grid."trajectory.radius": expected a non-empty'),
    ('base = "paper-6pi-10s"\n[grid]\n"trajectory.radiuss" = [1.0]\n', "point 0 (trajectory.radiuss = 1.0): trajectory.radiuss: unknown key"),
    ('base = "paper-6pi-10s"\n[grid]\n"trajectory.radius" = [2.0, -1.0]\n', "point 1 (trajectory.radius = -1.0): trajectory.radius"),
    ('base = "paper-6pi-10s"\n[grid]\n"gains.k3" = [1.0, 500.0]\n', "point 1 (gains.k3 = 500.0): gains.k3"),
    ('base = "paper-6pi-10s"\n[random]\nsamples = 3\n"gains.k3" = { gauss = [0, 1] }\n', 'random."gains.k3": expected one of'),
    ('base = "paper-6pi-10s"\n[random]\nsamples = 3\n"gains.k3" = { uniform = [3, 1] }\n', "expected finite lo < hi"),
    ('base = "paper-6pi-10s"\n[random]\nsamples = 3\n"gains.k3" = { loguniform = [0, 1] }\n', "expected 0 < lo"),
    ('base = "paper-6pi-10s"\n[random]\n"gains.k3" = { uniform = [1, 2] }\n', "random.samples: expected an integer"),
    ('base = "paper-6pi-10s"\n[grid]\n"disturbance.0.force" = [[1.0, 0.0, 0.0]]\n', "has no disturbance entries"),
    ('base = "paper-disturbance"\n[grid]\n"disturbance.5.force" = [[1.0, 0.0, 0.0]]\n', "disturbance has 1 entries"),
    ('base = "paper-6pi-10s"\n[grid]\n"trajectory.radius.x" = [1.0]\n', "trajectory.radius is a value, not a table"),
    ('base = "paper-6pi-10s"\n[grid]\n"gains.k3" = [1.0]\n[random]\nsamples = 2\n"gains.k3" = { uniform = [1, 2] }\n',
     "also in [grid]"),
    ('base = "paper-6pi-10s"\nlaws = ["stt", "no_such_law.py:law"]\n[grid]\n"gains.k3" = [1.0]\n',
     "sweep.toml.laws: no_such_law.py: no such file"),
    ('base = "paper-6pi-10s"\nlaws = ["stt"]\n[grid]\n"laws.stt.params.k1" = [1.0]\n',
     "laws.stt: the built-in laws take their parameters from [gains], [pid] and [dob]"),
])
def test_bad_specs_are_one_line_naming_the_file_and_key(tmp_path, text, needle):
    with pytest.raises(ConfigError) as err:
        points(load_spec(spec_file(tmp_path, text)))
    message = str(err.value)
    assert needle in message and "\n" not in message, message
    assert "sweep.toml" in message or "no scenario named" in message, message


def test_tasks_group_points_by_structure_and_fly_the_rest_alone(tmp_path):
    text = '''base = "paper-6pi-10s"
laws = ["stt", "pid"]
batch = 4
[grid]
"trajectory.radius" = [1.0, 2.0, 3.0, 4.0, 5.0]
"world.ground" = [false, true]
'''
    pts = points(load_spec(spec_file(tmp_path, text)))
    tasks = make_tasks(pts, ("stt", "pid"), 4)
    vectorised = [t for t in tasks if t.vectorised]
    alone = [t for t in tasks if not t.vectorised]
    assert sorted(len(t.indices) for t in vectorised) == [1, 4]        # 5 ground-free points, both laws at once
    assert all(t.laws == ("stt", "pid") for t in vectorised)
    assert all(not s.ground for t in vectorised for s in t.scenarios)
    assert all(s.ground for t in alone for s in t.scenarios) and all(len(t.indices) <= SCALAR_BATCH for t in alone)
    assert all(len(t.laws) == 1 for t in alone)
    assert sorted(i for t in tasks if "pid" in t.laws for i in t.indices) == list(range(10))
    assert len({t.key for t in tasks}) == len(tasks)
    assert [t.key for t in tasks] == [t.key for t in make_tasks(pts, ("stt", "pid"), 4)]


def test_a_point_is_summarised_by_its_worst_follower():
    s = {"diverged": False, "diverged_at_s": None, "diverged_reason": None, "max_tilt_deg": 40.0,
         "followers": {"uav1": {"final_rms_m": 0.1, "final_max_m": 0.3, "recovery_s": 2.0},
                       "uav2": {"final_rms_m": 0.2, "final_max_m": 0.25, "recovery_s": None}}}
    row = worst(s)
    assert (row["final_rms_m"], row["final_max_m"], row["recovery_s"]) == (0.2, 0.3, None)
