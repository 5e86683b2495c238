import math

from hawt_fdi_kf.pairing import Pairer


def test_exact_pairing_in_order():
    p = Pairer()
    assert p.add_rotor_speed(200, 1.0) == []
    assert p.add_tower_acceleration(200, 0.1) == []
    out = p.add_pitch_command(200, 0.2)
    assert [(s.stamp_ns, s.rotor_speed, s.acc_nodding, s.pitch_command) for s in out] == [(200, 1.0, 0.1, 0.2)]


def test_missing_partner_released_with_nan_after_later_complete():
    p = Pairer()
    p.add_rotor_speed(100, 1.0)
    p.add_pitch_command(100, 0.1)  # acceleration of 100 never comes
    p.add_rotor_speed(200, 1.1)
    p.add_tower_acceleration(200, 0.2)
    out = p.add_pitch_command(200, 0.3)
    assert [s.stamp_ns for s in out] == [100, 200]
    assert math.isnan(out[0].acc_nodding) and out[0].rotor_speed == 1.0
    assert p.counters["released_incomplete"] == 1


def test_duplicates_and_old_dropped_and_flush():
    p = Pairer()
    p.add_rotor_speed(100, 1.0)
    p.add_rotor_speed(100, 9.0)
    assert p.counters["dropped_duplicate"] == 1
    p.add_tower_acceleration(100, 0.0)
    assert len(p.add_pitch_command(100, 0.0)) == 1
    assert p.add_rotor_speed(100, 1.0) == [] and p.add_rotor_speed(50, 1.0) == []
    assert p.counters["dropped_old"] == 2
    p.add_rotor_speed(300, 1.0)
    out = p.flush()
    assert len(out) == 1 and math.isnan(out[0].pitch_command) and p.pending == 0


def test_bounded_memory():
    p = Pairer(max_pending=10)
    for k in range(1000):
        p.add_rotor_speed(k, 1.0)
    assert p.pending <= 11 and p.counters["overflow"] > 0
