"""The short summary printed after a launch: bag path, steps, message counts, rotor-speed range."""

from __future__ import annotations

from typing import Any

from hawt_bringup.launch import LaunchResult


def print_summary(cfg: dict[str, Any], res: LaunchResult) -> None:
    """Print the scenario, the loop's steps and speed and, when recorded, the bag's contents."""
    n = cfg["farm"]["turbines"]
    where = f"a farm of {n} turbines /wt01 ..." if n > 1 else f"namespace {cfg['namespace']}"
    print(f"scenario {cfg['name']!r}, {where}, pacing {cfg['pacing']}, seed {cfg['seed']}")
    print(
        f"steps: {res.steps} ({res.missed} missed) in {res.wall_s:.1f} s wall; "
        f"loop {res.loop_steps_per_s:.0f} steps/s"
        f" (start-up and shutdown excluded){' (interrupted)' if res.interrupted else ''}"
    )
    for name, rows in res.restarts.items():
        text = ", ".join(
            f"exit {r['code']} at {r['at']:.1f} s, respawned {r['respawn_s']:.1f} s later"
            for r in rows
        )
        print(f"restarted {name} {len(rows)}x ({text}); its filter restarted from scratch")
    if res.bag is None:
        return
    if n > 1:
        _farm_bags(cfg, res)
        return
    from hawt_bag.summary import bag_summary

    s = bag_summary(res.bag)
    print(f"bag: {res.bag}")
    for name, count in s["counts"].items():
        print(f"  {count:7d}  {name}")
    if s.get("rotor_speed"):
        lo, hi = s["rotor_speed"]
        bar = cfg["turbine"]["Omega_r"]
        print(
            f"rotor speed: {lo:.4f} .. {hi:.4f} rad/s "
            f"({(lo / bar - 1) * 100:+.1f} % .. {(hi / bar - 1) * 100:+.1f} % of {bar})"
        )
    for line in s.get("alarms", []):
        print(line)


def _farm_bags(cfg: dict[str, Any], res: LaunchResult) -> None:
    """A farm's bag(s): messages per topic."""
    from hawt_bag import BagReader

    bags = [res.bag]
    if cfg["farm"]["bag_per_turbine"]:
        bags = sorted(p for p in res.bag.iterdir() if p.is_dir())
    for bag in bags:
        with BagReader(bag) as r:
            counts = r.counts()
        print(f"bag: {bag} ({sum(counts.values())} messages, {len(counts)} topics)")
        for name, count in sorted(counts.items()):
            print(f"  {count:7d}  {name}")
