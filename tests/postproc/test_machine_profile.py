"""Machine profiles: loading, units, validation messages, command-line overrides."""

import math

import numpy as np
import pytest

from jerkpost.planner.errors import LimitError
from jerkpost.postproc.errors import InputError
from jerkpost.postproc.machine_profile import bundled_profiles, load_profile, merge_limits, resolve_profile_path

GOOD = """
name = "Test mill"
[units]
length = "mm"
time = "s"
[axis.x]
jerk = 5000
acceleration = 800
velocity = 100
[axis.y]
jerk = 4000
[axis.z]
jerk = 2000.5
velocity = 50
"""


def _write(tmp_path, text, name="m.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_bundled_profiles_load_and_are_realistic():
    profiles = bundled_profiles()
    assert {"linuxcnc_scurve", "industrial_mill"} <= set(profiles)
    for path in profiles.values():
        prof = load_profile(path)
        lim = merge_limits(prof)
        assert np.all(np.isfinite(lim.jerk)) and np.all(np.isfinite(lim.acceleration))
        assert np.all((lim.jerk >= 1000) & (lim.jerk <= 70000))  # docs/design/machines.md ranges
        assert np.all((lim.acceleration >= 500) & (lim.acceleration <= 6000))
        assert prof.name and prof.source
    assert resolve_profile_path("linuxcnc_scurve") == profiles["linuxcnc_scurve"]


def test_load_and_merge(tmp_path):
    prof = load_profile(_write(tmp_path, GOOD))
    lim = merge_limits(prof)
    np.testing.assert_array_equal(lim.jerk, [5000, 4000, 2000.5])
    np.testing.assert_array_equal(lim.acceleration, [800, math.inf, math.inf])
    np.testing.assert_array_equal(lim.velocity, [100, math.inf, 50])
    over = merge_limits(prof, {("jerk", 1): 500.0, ("velocity", 0): None})
    np.testing.assert_array_equal(over.jerk, [5000, 500, 2000.5])
    np.testing.assert_array_equal(over.velocity, [100, math.inf, 50])
    only = merge_limits(None, {("jerk", 0): 500.0, ("jerk", 1): 500.0})
    np.testing.assert_array_equal(only.jerk, [500, 500, math.inf])


def test_inch_profile_is_converted_once(tmp_path):
    text = GOOD.replace('length = "mm"', 'length = "inch"')
    lim = merge_limits(load_profile(_write(tmp_path, text)))
    assert lim.jerk[0] == pytest.approx(5000 * 25.4)
    assert lim.velocity[2] == pytest.approx(50 * 25.4)


@pytest.mark.parametrize(
    "edit, message",
    [
        (("jerk = 4000", "jerk = 0"), r"axis\.y\.jerk = 0 mm/s\^3 must be > 0"),
        (("jerk = 4000", "jerk = -4000"), r"axis\.y\.jerk = -4000 mm/s\^3 must be > 0"),
        (("jerk = 4000", "jerk = nan"), r"axis\.y\.jerk is not a number"),
        (("jerk = 4000", 'jerk = "fast"'), r"axis\.y\.jerk = 'fast' is not a number"),
        (("jerk = 4000", "jerk = true"), r"axis\.y\.jerk = True is not a number"),
        (("jerk = 4000", "jerk = inf"), r"axis\.y\.jerk = inf is not finite"),
        (("jerk = 4000", "jerks = 4000"), r"unknown key axis\.y\.jerks"),
        (('name = "Test mill"', ""), r"name = .* is missing"),
        (('name = "Test mill"', "name = 5"), r"name = 5 must be a string"),
        (('length = "mm"', 'length = "m"'), r"units\.length = 'm' must be"),
        (("[axis.z]", "[axis.w]"), r"unknown axis \[axis\.w\]"),
        (("[units]", "[unit]"), r"unknown key 'unit'"),
        (("velocity = 100", "velocity = 100 100"), r"not valid TOML"),
    ],
)
def test_bad_profiles_are_clear_errors(tmp_path, edit, message):
    text = GOOD.replace(*edit, 1)
    p = _write(tmp_path, text)
    with pytest.raises(InputError, match=message) as e:
        load_profile(p)
    # at the line of the edit (found by a sweep: no line was named); a missing key has none
    lines = [k for k, ln in enumerate(text.splitlines(), start=1) if edit[1] and edit[1] in ln]
    assert str(e.value).startswith(f"{p}:{lines[0]}: " if lines else f"{p}: "), (str(e.value), lines)


def test_missing_profile(tmp_path):
    with pytest.raises(InputError, match="machine profile not found"):
        load_profile(tmp_path / "nope.toml")


def test_bad_override_names_the_axis():
    with pytest.raises(LimitError, match=r"jerk\[Y\] = -1 must be > 0"):
        merge_limits(None, {("jerk", 1): -1.0})
