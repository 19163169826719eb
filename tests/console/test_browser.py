"""The page in a real browser (Debian's chromium, driven by Playwright) against a site of
processes: the map and the robots load, floors switch, a guidance chosen from the lists goes to
whichever robot the dispatcher picks and is watched to `succeeded` while the robot moves, a task
to a blocked place shows the refusal's reason beside the form, a task is cancelled, a SPARQL query
fills a table. Screenshots go to out/console-*.png."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from schemas import ChangeKind, MapChange, MapUpdate, UpdateAck
from services.common.client import request
from tests.console.conftest import Site

CHROMIUM = Path("/usr/bin/chromium")
OUT = Path(__file__).parents[2] / "out"

pytestmark = pytest.mark.skipif(not CHROMIUM.exists(), reason="needs Debian's chromium at /usr/bin/chromium "
                                                             "(apt-get install chromium; .ci/run installs it)")


def _block(site: Site, place: str, kind: ChangeKind) -> None:
    ack = request(site.session, site.keys.update, MapUpdate(changes=(MapChange(kind=kind, subject=place),),
                                                            source="test"), UpdateAck, 30.0)
    assert ack.applied >= 1


def test_the_operator_page(site: Site) -> None:
    from playwright.sync_api import expect, sync_playwright

    OUT.mkdir(exist_ok=True)
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(CHROMIUM), args=["--no-sandbox"])
        try:
            page = browser.new_page(viewport={"width": 1500, "height": 950})
            errors: list[str] = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.set_default_timeout(60_000)
            page.goto(site.url + "/")
            # the map of the first view, then floor 1 with its places, doors, elevators and robots
            expect(page.locator("#views button")).to_have_count(4)
            page.locator("#views button", has_text="floor1").click()
            expect(page.locator("#map polygon[data-place='corridor11']")).to_have_count(1)
            expect(page.locator("#map polygon.elevator").first).to_be_visible()
            expect(page.locator("#map circle.door").first).to_be_visible()
            expect(page.locator("#robots tbody tr")).to_have_count(4)
            expect(page.locator("#map g.robot").first).to_be_visible()
            expect(page.locator("#status")).to_have_text("live")

            # a guidance from the lists, to any robot (where each stands first: a short trip may be
            # over before the page is read again)
            cells = page.locator("#robots tbody tr")
            before = {cells.nth(i).get_attribute("data-robot"): cells.nth(i).locator("td.place").inner_text()
                      for i in range(cells.count())}
            page.select_option("#f-task", "guidance")
            page.select_option("#f-robot", "")
            page.select_option("#f-goal", "corridor14")
            page.click("#f-submit")
            accepted = page.locator("#accepted")
            expect(accepted).to_contain_text("assigned to ")
            text = accepted.inner_text()
            m = re.match(r"(\S+): assigned to (\S+)", text)
            assert m, text
            task_id, robot = m.groups()
            place = page.locator(f"#robots tr[data-robot='{robot}'] td.place")
            assert before.get(robot) not in (None, "corridor14"), before  # it was elsewhere
            expect(page.locator(f"#tasks tr[data-task='{task_id}'] td.state")).to_have_text("succeeded", timeout=180_000)
            expect(place).to_have_text("corridor14", timeout=30_000)  # it moved there, as the bus told the page
            page.screenshot(path=str(OUT / "console-floor1.png"))

            # a place reported blocked: the map shows it, and a task there is refused with the reason
            _block(site, "corridor36", ChangeKind.PLACE_BLOCKED)
            try:
                page.locator("#views button", has_text="floor3").click()
                expect(page.locator("#map polygon.blocked[data-place='corridor36']")).to_have_count(1)
                page.select_option("#f-goal", "corridor36")
                page.click("#f-submit")
                refusal = page.locator("#refusal")
                expect(refusal).to_contain_text("refused")
                expect(page.locator("#form-result")).to_contain_text("corridor36")
                expect(page.locator("#form-result")).to_contain_text("blocked")
                page.screenshot(path=str(OUT / "console-refusal.png"))
            finally:
                _block(site, "corridor36", ChangeKind.PLACE_CLEARED)

            # a long patrol, cancelled from the task list
            page.select_option("#f-task", "patrol")
            page.select_option("#f-robot", "kirobot1")
            expect(page.locator("#f-region option[value='floor2']")).to_have_count(1)
            page.select_option("#f-region", "floor2")
            page.click("#f-submit")
            expect(page.locator("#accepted")).to_contain_text("kirobot1")
            patrol = page.locator("#accepted").inner_text().split(":")[0]
            row = page.locator(f"#tasks tr[data-task='{patrol}']")
            row.locator("button.cancel").click()
            expect(row.locator("td.state")).to_have_text("cancelled", timeout=120_000)

            # SPARQL as a table
            page.click("#sparql-run")
            expect(page.locator("#sparql-results thead th")).to_have_count(2)
            expect(page.locator("#sparql-results tbody tr")).to_have_count(4)
            expect(page.locator("#sparql-results tbody")).to_contain_text("kirobot1")
            page.locator("#views button", has_text="floor1").click()
            page.screenshot(path=str(OUT / "console.png"))
            assert not errors, errors
        finally:
            browser.close()
