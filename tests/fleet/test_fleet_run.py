"""A fleet run through the bus (12 robots, 60 tasks on the paper site, one robot killed mid-run):
every feasible task finished, no robot refused by the simulator in a shared place, no deadlock,
every wait explained, and the killed robot's tasks finished by others."""

from __future__ import annotations

from bench.fleet_run import run_fleet


def test_twelve_robots_sixty_tasks_and_a_robot_killed_mid_run() -> None:
    r = run_fleet("paper", robots=12, tasks=60, seed=1, speedup=150.0, kill="kirobot1_c2", timeout=240.0)
    assert r.unfinished == 0, r  # a deadlock (or a lost task) would leave tasks without an end
    assert not r.failed, r.failed
    assert r.succeeded + r.refused == 60 and r.succeeded >= 50, r
    assert r.refusals == 0 and r.violations == 0, r.refusal_reasons  # never two robots in one shared place
    assert r.unexplained_waits == 0 and r.still_held == 0
    assert sum(len(v) for v in r.waits.values()) > 0  # the robots did reserve shared places
    assert r.moved >= 1  # the killed robot's tasks went to others, and (above) finished
    assert r.capable_bound >= r.bound > 0  # robots that cannot do a task make the bound no looser
    assert abs(sum(r.shares.values()) - 1.0) < 0.02, r.shares  # every robot second is in one state
    assert r.critical and r.critical_shares["executing"] > 0
