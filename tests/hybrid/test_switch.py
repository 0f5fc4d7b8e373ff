import pytest

from huma.hybrid.switch import DistanceTrigger, EveryStepTrigger, PscWindowSwitch, SwitchConfig
from huma.errors import HumaError


def run(switch, distances):
    return [switch.update(d) for d in distances]


def test_psc_w_is_the_mean_of_the_last_w_signals():
    s = PscWindowSwitch(SwitchConfig(theta=0.8, window=5))
    fired = run(s, [2.0, 2.0, 2.0, 0.9, 2.0, 2.0, 0.8])
    # window after each step: 1,1,1,0.75,0.8,0.833.. then [1,0,1,1,0] = 0.6
    assert fired == [False, False, False, True, False, False, True]
    assert s.psc_w == pytest.approx(0.6)


def test_window_drops_old_signals():
    s = PscWindowSwitch(SwitchConfig(theta=0.8, window=3))
    run(s, [0.5, 0.5, 0.5])
    assert s.psc_w == 0.0
    assert run(s, [5.0, 5.0]) == [True, True]  # [0,1,1] = 0.67 < 0.8
    assert run(s, [5.0]) == [False]  # the last violation has left the window
    assert s.psc_w == 1.0


def test_distance_exactly_at_radius_is_not_compliant():
    s = PscWindowSwitch(SwitchConfig(theta=0.5, window=1))
    assert run(s, [1.0, 1.0000001]) == [True, False]


def test_comparison_lt_versus_le_at_the_edge():
    seq = [5.0, 5.0, 5.0, 5.0, 0.5]  # PSC_W = 4/5 = 0.8 exactly at the last step
    assert run(PscWindowSwitch(SwitchConfig(theta=0.8, window=5, comparison="lt")), seq)[-1] is False
    assert run(PscWindowSwitch(SwitchConfig(theta=0.8, window=5, comparison="le")), seq)[-1] is True


def test_window_size_changes_when_it_fires():
    seq = [5.0] * 10 + [0.5, 5.0, 0.5]
    w10 = run(PscWindowSwitch(SwitchConfig(theta=0.85, window=10)), seq)
    w2 = run(PscWindowSwitch(SwitchConfig(theta=0.85, window=2)), seq)
    assert w10[-3:] == [False, False, True]  # 0.9, 0.9, 0.8
    assert w2[-3:] == [True, True, True]  # 0.5, 0.5, 0.5


def test_reset_empties_the_window():
    s = PscWindowSwitch()
    run(s, [0.1] * 5)
    s.reset()
    assert s.psc_w == 1.0 and s.update(3.0) is False


@pytest.mark.parametrize("kw", [dict(theta=1.5), dict(theta=0.0), dict(window=0), dict(window=2.5),
                                dict(comparison="gt"), dict(theta=1.0, comparison="le"), dict(radius=0.0)])
def test_inconsistent_settings_are_one_line_errors(kw):
    with pytest.raises(HumaError) as err:
        SwitchConfig(**kw)
    assert "\n" not in str(err.value)


def test_distance_trigger_and_every_step_trigger():
    t = DistanceTrigger(1.5)
    assert run(t, [2.0, 1.5, 1.49]) == [False, False, True]
    assert t.psc_w == 0.0
    assert run(EveryStepTrigger(), [100.0, 0.1]) == [True, True]
