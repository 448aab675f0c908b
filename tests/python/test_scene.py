"""Scene: load, dict, item access and the CLI's --set checks and messages."""
import pytest

from conftest import DISKS, cli


def test_load_and_get(ss):
    s = ss.Scene.load(DISKS)
    assert s["system.n"] == 256
    assert s["physics.shear_rate"] == 2e-3
    assert s["integrator.method"] == "heun"
    assert isinstance(s["system"], dict) and s["system"]["n"] == 256
    with pytest.raises(KeyError):
        s["system.no_such_key"]


def test_set_goes_through_validation(ss):
    s = ss.Scene.load(DISKS)
    s["physics.shear_rate"] = 1e-4
    s["system.n"] = 128
    s["output.per_particle"] = ["velocity", "force"]
    assert s["physics.shear_rate"] == 1e-4 and s["system.n"] == 128
    assert s["output.per_particle"] == ["velocity", "force"]
    assert s.overrides == ["physics.shear_rate=1e-4", "system.n=128",
                           'output.per_particle=["velocity", "force"]']
    # The resolved scene is what the CLI resolves with the same --set.
    p = cli("validate", DISKS, "--set", "physics.shear_rate=1e-4", "--set", "system.n=128",
            "--set", 'output.per_particle=["velocity","force"]')
    assert s.to_toml() == p.stdout


@pytest.mark.parametrize("key,value", [
    ("system.nn", 3),                 # unknown key
    ("system.n", "abc"),              # wrong type
    ("system.n", -5),                 # out of range
    ("integrator.method", "leapfrog"),  # unknown name
    ("physics.shear_rate", [1, 2]),   # an array where a number belongs
])
def test_bad_value_raises_the_cli_message(ss, key, value):
    s = ss.Scene.load(DISKS)
    before = s.to_toml()
    with pytest.raises(ValueError) as err:
        s[key] = value
    msg = str(err.value)
    assert key in msg
    # The same override on the command line: the same message.
    text = value if isinstance(value, str) else repr(value).replace(" ", "")
    if isinstance(value, str):
        text = '"%s"' % value
    p = cli("validate", DISKS, "--set", "%s=%s" % (key, text), check=False)
    assert p.returncode == 2
    assert p.stderr.strip() == "spheroshear: error: " + msg
    assert s.to_toml() == before  # a refused value changes nothing


def test_bad_key_in_a_file_names_its_line(ss, tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("[system]\nn = 64\nbogus = 1\n")
    with pytest.raises(ValueError, match=r"bad\.toml:3: system\.bogus: unknown key"):
        ss.Scene.load(f)


def test_missing_file_is_an_oserror(ss, tmp_path):
    with pytest.raises(OSError, match="cannot read scene file"):
        ss.Scene.load(tmp_path / "none.toml")


def test_python_type_that_has_no_toml_value(ss):
    s = ss.Scene.load(DISKS)
    with pytest.raises(ValueError, match="system.n: cannot set a value of Python type object"):
        s["system.n"] = object()


def test_dict_scene(ss):
    s = ss.Scene({"system": {"n": 32, "packing_fraction": 0.8, "asphericity": 0.0},
                  "physics": {"shear_rate": 1e-3}, "run": {"strain": 0.5, "discard_strain": 0.1}})
    assert s["system.n"] == 32 and s["physics.shear_rate"] == 1e-3
    assert s["integrator.dt"] == 0.02  # defaults fill the rest
    flat = ss.Scene({"system.n": 32, "system.packing_fraction": 0.8, "system.asphericity": 0.0,
                     "physics.shear_rate": 1e-3, "run.strain": 0.5, "run.discard_strain": 0.1})
    assert flat.to_dict() == s.to_dict()
    with pytest.raises(ValueError, match="system.nn: unknown key"):
        ss.Scene({"system": {"nn": 3}})
    with pytest.raises(ValueError, match="run.strain"):
        ss.Scene({"run": {"strain": 1.0, "discard_strain": 2.0}})


def test_save_round_trip(ss, tmp_path):
    s = ss.Scene.load(DISKS)
    s["system.n"] = 100
    s.save(tmp_path / "s.toml")
    assert ss.Scene.load(tmp_path / "s.toml")["system.n"] == 100


def test_update_sets_several_keys_at_once(ss):
    s = ss.Scene.load(DISKS)
    # One at a time the first would be refused (discard_strain >= strain).
    with pytest.raises(ValueError, match="run.discard_strain: must be < run.strain"):
        s["run.strain"] = 0.4
    s.update({"run": {"strain": 0.4, "discard_strain": 0.1}, "system.n": 100})
    assert (s["run.strain"], s["run.discard_strain"], s["system.n"]) == (0.4, 0.1, 100)
    with pytest.raises(ValueError, match="system.n"):
        s.update({"system.n": 0, "run.strain": 0.5})
    assert s["run.strain"] == 0.4  # a refused update changes nothing
    loaded = ss.Scene.load(DISKS, set=["run.strain=0.4", "run.discard_strain=0.1", "system.n=100"])
    assert loaded.to_dict() == s.to_dict()
