"""The gap study's counting (studies/gap_study.py): a gap re-initialises the estimator and a
fault-free KF raises no pitch alarm after it at the default point (measured 0 ERROR after 16)."""

import lab_paths  # noqa: F401  (studies/ on sys.path)
from gap_study import count_rises


def test_a_gap_re_initialises_and_the_kf_raises_no_alarm_after_it():
    c = count_rises("kf", seeds=1, duration=700.0, after=60.0, overrides=[])
    assert c.gaps == 1 and c.hours == 700.0 / 3600.0  # the 10 s gap at 600 s only
    assert c.error_after_gap == [] and c.rises_elsewhere == 0
