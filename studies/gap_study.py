"""False alarms after gaps in the samples: fault-free runs with two gaps cut out of them.

Each seed is a fault-free run of ``duration`` s with the samples of a 10 s gap at 600 s and a
25 s gap at 1200 s removed (both longer than ``guard.gap_reset``: the estimator
re-initialises). A pitch alarm (``pitch_gain`` / ``pitch_delay``) that rises to WARN or ERROR
within ``after`` s of a gap's end counts against that gap; one rising elsewhere counts in the
rest of the run. ``--set`` overrides the scenario (e.g. ``wind.turbulence_intensity=0.25``).

    python studies/gap_study.py --seeds 8 kf imm_gain imm_delay
"""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict, dataclass, field

from hawt_common.config import load_scenario
from hawt_controller.closed_loop import simulate
from hawt_fdi_common.registry import kind_names
from hawt_fdi_common.run import make_estimator

GAPS = ((600.0, 10.0), (1200.0, 25.0))  # (start, length) [s]


@dataclass
class GapCounts:
    """Alarm rises of one estimator kind over the seeds: (seed, gap length, time) each."""

    kind: str
    gaps: int = 0
    warn_after_gap: list[tuple[int, float, float]] = field(default_factory=list)
    error_after_gap: list[tuple[int, float, float]] = field(default_factory=list)
    rises_elsewhere: int = 0
    hours: float = 0.0


def count_rises(kind: str, seeds: int, duration: float, after: float,
                overrides: list[str]) -> GapCounts:  # fmt: skip
    """The pitch alarm rises after each gap and elsewhere, over ``seeds`` seeds (100, 101, ...)."""
    out = GapCounts(kind)
    for seed in range(seeds):
        cfg = load_scenario(None, [f"duration={duration}", "faults.gain.kind=none",
                                   f"seed={100 + seed}", *overrides])  # fmt: skip
        run = simulate(cfg)
        cols = (run["rotor_speed"], run["acc_nodding"], run["pitch_command"])
        est = make_estimator(kind, cfg)
        last = 0
        for row in zip(run.stamps_ns.tolist(), *(c.tolist() for c in cols)):
            t = row[0] * 1e-9
            if any(s <= t < s + n for s, n in GAPS):
                continue
            alarm = est.advance(*row)[1]
            level = alarm.level if alarm.fault_type.startswith("pitch") else 0
            if level > last:
                gap = next((n for s, n in GAPS if s + n <= t < s + n + after), None)
                if gap is None:
                    out.rises_elsewhere += 1
                else:
                    hit = (seed, gap, round(t, 1))
                    (out.error_after_gap if level == 2 else out.warn_after_gap).append(hit)
            last = level
        out.gaps += sum(s + n < duration for s, n in GAPS)
        out.hours += duration / 3600.0
    return out


def main(argv: list[str] | None = None) -> None:
    """Print (and with ``--json`` write) the counts of each kind."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("kinds", nargs="+", choices=kind_names())
    p.add_argument("--seeds", type=int, default=8)
    p.add_argument("--duration", type=float, default=1800.0)
    p.add_argument("--after", type=float, default=60.0, help="s after a gap's end")
    p.add_argument("--set", action="append", default=[], help="a scenario override")
    p.add_argument("--json", help="write the counts to this file")
    a = p.parse_args(argv)
    results = []
    for kind in a.kinds:
        c = count_rises(kind, a.seeds, a.duration, a.after, a.set)
        results.append(asdict(c))
        print(f"{kind}: after {c.gaps} gaps: {len(c.warn_after_gap)} WARN rises "
              f"{c.warn_after_gap}, {len(c.error_after_gap)} ERROR rises {c.error_after_gap}; "
              f"elsewhere {c.rises_elsewhere} rises in {c.hours:.1f} h", flush=True)  # fmt: skip
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({"overrides": a.set, "seeds": a.seeds, "results": results}, fh, indent=1)


if __name__ == "__main__":
    main()
