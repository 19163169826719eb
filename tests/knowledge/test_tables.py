"""Table 4 and Table 5 through the real pipeline (site -> reasoner -> counts), against the paper."""

from __future__ import annotations

from tosmnav.tables import PAPER_TABLE4, PAPER_TABLE5, compute


def test_table4_and_table5_on_the_paper_site() -> None:
    tbox, t4, t5, _totals = compute("paper")
    assert (t4.objects, t4.places, t4.robots) == (114, 152, 4)
    for ours, paper in ((t4.object_property_assertions, PAPER_TABLE4["object property assertions"]),
                        (t4.data_property_assertions, PAPER_TABLE4["data property assertions"])):
        assert abs(ours - paper) <= 0.10 * paper
    assert tbox["classes"] >= 63 and tbox["object properties"] >= 13
    for robot, (asserted, cwa, cngt, objects, places, _total) in PAPER_TABLE5.items():
        c = t5[robot]
        assert (c.can_working_at_asserted, c.can_working_at, c.can_not_go_through, c.objects) == (
            asserted, cwa, cngt, objects), robot
        if robot != "smartcookie1":  # the one count no shared definition can meet (data/README.md)
            assert c.places == places, robot
    assert t5["smartcookie1"].places == 45


def test_skku_counts() -> None:
    _tbox, t4, t5, _totals = compute("skku")
    assert (t4.objects, t4.places, t4.robots) == (20, 62, 1)
    assert list(t5) == ["kirobot2"]
