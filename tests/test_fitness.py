import math

import pytest

from marta.errors import MartaInputError
from marta.fitness import (
    FITNESS,
    THESIS_FITNESS,
    EpisodeSummary,
    evaluate_all,
    ff1,
    ff2,
    ff3,
    ff4,
    fitness_of,
)


def ep(dx, dy=0.0, t=35.0, fell=False, duration=35.0):
    return EpisodeSummary(dx_m=dx, dy_m=dy, time_s=t, fell=fell, duration_s=duration)


def test_ff1_forward_only():
    assert ff1(ep(1.5)) == pytest.approx(150.0)
    assert ff1(ep(-0.7)) == 0.0
    assert ff1(ep(0.0, dy=3.0)) == 0.0


def test_ff2_adds_time():
    assert ff2(ep(1.5, t=35.0)) == pytest.approx(150.0 + 28.0)
    assert ff2(ep(-2.0, t=10.0, fell=True)) == pytest.approx(8.0)


def test_ff3_discounts_lateral_drift():
    assert ff3(ep(1.0, dy=-0.2, t=20.0, fell=True)) == pytest.approx(100 * (1.0 - 0.2) + 16.0)
    assert ff3(ep(-1.0, dy=0.3, t=5.0, fell=True)) == pytest.approx(-30.0 + 4.0)


def test_ff4_diagonal_and_negative_dx():
    dx, dy = 0.6, 0.8
    assert ff4(ep(dx, dy)) == pytest.approx(100 * (0.6 + 0.25 * 1.0) + 3.5)
    # dx is not clipped in eq. 113: walking backwards is punished
    assert ff4(ep(-0.6, 0.8)) == pytest.approx(100 * (-0.6 + 0.25) + 3.5)


@pytest.mark.parametrize(
    "t,fell,penalty",
    [(14.99, True, -30.0), (15.0, True, 0.0), (2.0, True, -30.0), (35.0, False, 0.0)],
)
def test_ff4_penalty_rule(t, fell, penalty):
    s = ep(0.5, 0.0, t=t, fell=fell)
    base = 100 * (0.5 + 0.25 * 0.5) + 0.1 * t
    assert ff4(s) == pytest.approx(base + penalty)


def test_ff4_no_penalty_when_not_fallen_in_a_short_trial():
    # a 10 s trial that ends standing is not a fall before 15 s
    assert ff4(ep(0.0, t=10.0, fell=False, duration=10.0)) == pytest.approx(1.0)


def test_registry_and_evaluate_all():
    assert list(THESIS_FITNESS) == ["FF1", "FF2", "FF3", "FF4"]
    assert FITNESS["FF3"] is ff3
    s = ep(1.0, 0.1, t=12.0, fell=True)
    got = evaluate_all(s)
    assert list(got) == ["FF1", "FF2", "FF3", "FF4"]
    assert got == {"FF1": ff1(s), "FF2": ff2(s), "FF3": ff3(s), "FF4": ff4(s)}
    assert all(isinstance(v, float) for v in got.values())
    assert evaluate_all(s, ["FF4"]) == {"FF4": ff4(s)}


def test_fitness_of():
    assert fitness_of("FF2") is ff2
    assert fitness_of("ff4") is ff4
    with pytest.raises(MartaInputError, match="FF1, FF2, FF3, FF4"):
        fitness_of("FF9")


def test_summary_validation_and_time_cap():
    with pytest.raises(ValueError, match="dx_m"):
        ep(math.nan)
    with pytest.raises(ValueError, match="time_s"):
        ep(0.0, t=-1.0)
    with pytest.raises(ValueError, match="exceeds"):
        ep(0.0, t=36.0)
    s = ep(0.0, t=35.0 + 1e-12)  # step-counting rounding is tolerated and capped
    assert s.t == 35.0
    with pytest.raises(AttributeError):
        s.dx_m = 1.0  # frozen


def test_ff6_is_ff5_above_the_speed_floor_and_charges_each_missing_metre_below_it():
    from marta.fitness import FF6_MIN_SPEED_M_S, EpisodeSummary, ff5, ff6

    fast = EpisodeSummary(dx_m=4.5, dy_m=0.2, time_s=20.0, fell=False, duration_s=20.0)
    assert ff6(fast) == ff5(fast)
    slow = EpisodeSummary(dx_m=2.5, dy_m=0.2, time_s=20.0, fell=False, duration_s=20.0)
    assert ff6(slow) == pytest.approx(ff5(slow) - 100.0 * (FF6_MIN_SPEED_M_S * 20.0 - 2.5))
    fell = EpisodeSummary(dx_m=0.5, dy_m=0.0, time_s=5.0, fell=True, duration_s=20.0)
    assert ff6(fell) == pytest.approx(ff5(fell) - 100.0 * 0.5 * (5.0 / 20.0) ** 2)


def test_ff7_caps_speed_at_the_bar_need_and_charges_a_fall_a_whole_trial():
    from marta.fitness import FF7_MAX_SPEED_M_S, ff5, ff7

    cap = FF7_MAX_SPEED_M_S * 20.0  # 5 m in a 20 s trial
    slow = ep(4.0, 0.2, t=20.0, duration=20.0)
    assert ff7(slow) == pytest.approx(ff5(slow))  # below the cap and up: FF5
    # Beyond the cap, extra speed buys nothing (FF5 would pay for it).
    assert ff7(ep(6.0, t=20.0, duration=20.0)) == ff7(ep(cap, t=20.0, duration=20.0))
    assert ff5(ep(6.0, t=20.0, duration=20.0)) > ff5(ep(cap, t=20.0, duration=20.0))
    # A walker that falls at 19 s after 4.75 m scores below one that walks 4 m and stays
    # up, by more than the upright walker's whole distance term; under FF5 it scores above
    # one that walks 3 m.
    late_fall = ep(4.75, t=19.0, fell=True, duration=20.0)
    assert ff5(late_fall) > ff5(ep(3.0, t=20.0, duration=20.0))
    assert ff7(ep(4.0, t=20.0, duration=20.0)) - ff7(late_fall) > 100.0 * 4.0
    # Standing still beats a walker that falls early in every trial (why FF7 is not for a
    # first search), and a walker that stays up beats standing by far.
    assert ff7(ep(0.0, t=20.0, duration=20.0)) > ff7(ep(1.0, t=8.0, fell=True, duration=20.0))
    assert ff7(ep(3.0, t=20.0, duration=20.0)) > 10 * ff7(ep(0.0, t=20.0, duration=20.0))
    assert FITNESS["FF7"] is ff7


def test_ff8_asks_for_speed_on_the_flat_floor_only():
    from dataclasses import replace

    from marta.fitness import ff5, ff6, ff8

    slow = ep(2.5, 0.2, t=20.0, duration=20.0)
    assert slow.flat_floor  # a summary is of the flat floor unless it says otherwise
    assert ff8(slow) == ff6(slow) < ff5(slow)
    on_bumps = replace(slow, flat_floor=False)
    assert ff8(on_bumps) == ff5(on_bumps)
    assert FITNESS["FF8"] is ff8


def test_a_trial_knows_whether_it_walked_the_flat_floor(tmp_path):
    import marta
    from marta import scenes
    from marta.fitness import ff5, ff6

    flat = marta.walk(trials=1, seconds=1.0, seed=3, say=None).trials[0]
    bumps = scenes.write_scene(scenes.bumps(5.0, 641), tmp_path / "b.xml")
    rough = marta.walk(trials=1, seconds=1.0, seed=3, scene=bumps, say=None).trials[0]
    # 1 s is far under 0.2 m/s, so FF6 < FF5; FF8 follows FF6 on the flat floor only.
    for t, same in ((flat, "FF6"), (rough, "FF5")):
        assert t["fitness"]["FF8"] == t["fitness"][same]
    assert flat["fitness"]["FF6"] < flat["fitness"]["FF5"]
    assert rough["fitness"]["FF6"] < rough["fitness"]["FF5"]
    assert ff5 is FITNESS["FF5"] and ff6 is FITNESS["FF6"]
