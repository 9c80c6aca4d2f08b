"""The review page of `-f html`: valid HTML5, self-contained, accessible figures, user text escaped,
the verdict the JSON's; and rendered in a real browser (headless Chromium over the DevTools
protocol): no console error, no network request, every figure drawn, a screenshot that is not
blank, the verdict's text the JSON's.

The hostile specs of tests/data/hostile-html/ are valid designs whose names, descriptions and
comments are markup (<script>, </svg>, quotes that close attributes, comment ends).
"""

from __future__ import annotations

import base64
import io
import json
import os
import re
import select
import shutil
import subprocess
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from cdm_cli.cli import app

html5lib = pytest.importorskip("html5lib")

ROOT = Path(__file__).resolve().parents[2]
SPECS = ROOT / "specs"
HOSTILE = ROOT / "tests" / "data" / "hostile-html"
XHTML = "{http://www.w3.org/1999/xhtml}"
SVG = "{http://www.w3.org/2000/svg}"
SECTIONS = ["verdict", "plant", "gains", "step", "load-step", "loop", "diagram", "sampled", "warnings", "spec"]
runner = CliRunner()


def _run(*args: str) -> tuple[int, str]:
    result = runner.invoke(app, list(args))
    assert result.exit_code in (0, 1), result.output
    return result.exit_code, result.stdout


def _page(tmp_path: Path, command: str, *args: str) -> tuple[int, str]:
    out = tmp_path / f"{command}.html"
    code, _ = _run(command, *args, "-f", "html", "-o", str(out))
    return code, out.read_text(encoding="utf-8")


def _json(command: str, *args: str) -> dict:
    return json.loads(_run(command, *args, "-f", "json")[1])


def _parse(text: str):
    """The page through html5lib's strict parser: any parse error raises."""
    return html5lib.HTMLParser(strict=True, namespaceHTMLElements=True).parse(text)


def _text(element) -> str:
    return "".join(element.itertext())


def _assert_self_contained(text: str, tree) -> None:
    """No script, no external style, font or image: nothing a browser would fetch."""
    assert not tree.findall(f".//{XHTML}script") and not tree.findall(f".//{SVG}script")
    for tag in ("link", "img", "iframe", "object", "embed", "base"):
        assert not tree.findall(f".//{XHTML}{tag}"), tag
    for element in tree.iter():
        for name, value in element.attrib.items():
            local = name.split("}")[-1]
            if local in ("src", "href", "action", "srcset", "data"):
                # an id in the page, or the raster of a large robustness cloud, inline
                assert value.startswith(("#", "data:image/png;base64,")), (element.tag, name, value[:80])
            assert not local.startswith("on"), (element.tag, name)  # no event handlers
    style = "".join(_text(s) for s in tree.findall(f".//{XHTML}style"))
    assert "@import" not in style and "@font-face" not in style and "url(" not in style


def _assert_accessible_figures(tree, count: int) -> None:
    """Every figure a <figure> with a non-empty <figcaption>, its SVG role="img" with an
    aria-label and a <title> of the same text."""
    figures = tree.findall(f".//{XHTML}figure")
    assert len(figures) == count
    for element in figures:
        caption = element.find(f"{XHTML}figcaption")
        assert caption is not None and _text(caption).strip()
        svg = element.find(f"{SVG}svg")
        assert svg is not None and svg.get("role") == "img" and svg.get("aria-label")
        title = svg.find(f"{SVG}title")
        assert title is not None and _text(title) == svg.get("aria-label") == _text(caption)


def _ids(tree) -> list[str]:
    return [element.get("id") for element in tree.iter() if element.get("id")]


@pytest.fixture(scope="module")
def pages(tmp_path_factory):
    """Design pages and their JSON: the measured drive (as built), and the benchmark drive with a
    sampled loop that misses a requirement (exit 1)."""
    folder = tmp_path_factory.mktemp("pages")
    measured = [str(SPECS / "measured-drive.yaml")]
    sampled = [str(SPECS / "benchmark-drive.yaml"), "--sample-time", "1e-3"]
    return {
        "measured": (_page(folder, "design", *measured), _json("design", *measured)),
        "sampled": (_page(folder, "design", *sampled), _json("design", *sampled)),
    }


@pytest.mark.parametrize("name", ["measured", "sampled"])
def test_design_page_is_valid_self_contained_and_in_the_review_order(pages, name):
    (code, text), data = pages[name]
    assert code == (0 if data["all_met"] else 1)
    tree = _parse(text)
    _assert_self_contained(text, tree)
    _assert_accessible_figures(tree, 6)
    sections = [s.get("id") for s in tree.findall(f".//{XHTML}main/{XHTML}section")]
    assert sections == [s for s in SECTIONS if s != "sampled" or "discrete" in data]
    ids = _ids(tree)
    assert len(ids) == len(set(ids)), "every id once: the SVGs' ids are prefixed per figure"
    from cdm_cli import __version__

    assert f"cdm {__version__}" in _text(tree.find(f".//{XHTML}footer"))


def _verdict_cells(tree) -> dict:
    """(check, plant) -> (data-met, text) of the verdict table."""
    cells = {}
    for cell in tree.find(f".//{XHTML}table[@id='verdict-table']").iter(f"{XHTML}td"):
        if cell.get("data-check"):
            cells[(cell.get("data-check"), cell.get("data-plant"))] = (cell.get("data-met"), _text(cell))
    return cells


def _expected_verdicts(data: dict) -> dict:
    """(check, plant) -> met, read from the JSON of the same command."""
    expected = {("stable", "ideal"): data["robustness"]["stable"], ("not_degenerate", "ideal"): not data["degenerate"]}
    for check in data["requirements"]:
        expected[(check["name"], "ideal")] = check["met"]
    if data.get("target"):
        expected[("target", "ideal")] = data["target"]["met"]
    if data.get("actual"):
        expected[("stable", "actual")] = data["actual"]["robustness"]["stable"]
        for check in data["actual"]["requirements"]:
            expected[(check["name"], "actual")] = check["met"]
    if data.get("discrete"):
        expected[("stable", "sampled")] = data["discrete"]["stable"]
        expected[("not_degenerate", "sampled")] = not data["discrete"]["degenerate"]
        for check in data["discrete"]["requirements"]:
            expected[(check["name"], "sampled")] = check["met"]
    return expected


@pytest.mark.parametrize("name", ["measured", "sampled"])
def test_design_page_verdict_is_the_json_verdict(pages, name):
    (_, text), data = pages[name]
    tree = _parse(text)
    cells = _verdict_cells(tree)
    expected = _expected_verdicts(data)
    assert set(cells) == set(expected)
    for key, met in expected.items():
        flag, words = cells[key]
        assert flag == str(met).lower(), key
        assert words.endswith("not met") is (not met), (key, words)
    box = tree.find(f".//{XHTML}div[@data-all-met]")
    assert box.get("data-all-met") == str(data["all_met"]).lower()
    assert _text(box.find(f".//{XHTML}p")).startswith("MET:" if data["all_met"] else "NOT MET:")


def test_the_sampled_page_shows_the_missed_requirement_and_the_difference_equation(pages):
    (_, text), data = pages["sampled"]
    tree = _parse(text)
    assert not data["all_met"] and not data["discrete"]["all_met"]
    assert _verdict_cells(tree)[("phase_margin_min_deg", "sampled")][0] == "false"
    sampled = _text(tree.find(f".//{XHTML}section[@id='sampled']"))
    assert data["discrete"]["controller"]["difference_equation"] in sampled


def test_measured_page_states_the_plant_as_given_derived_and_as_built(pages):
    (_, text), data = pages["measured"]
    plant = _text(_parse(text).find(f".//{XHTML}section[@id='plant']"))
    for value in (
        data["plant"]["measured"]["omega_a"],
        data["plant"]["physical"]["Jl"],
        data["plant"]["physical"]["Ks"],
        data["actual"]["plant"]["delay_s"],
    ):
        assert f"{value:.6g}" in plant
    gains = _text(_parse(text).find(f".//{XHTML}section[@id='gains']"))
    assert f"{data['gains']['physical']['Ki']:.6g}" in gains and "N m/rad" in gains


@pytest.fixture(scope="module")
def hostile_pages(tmp_path_factory):
    """spec -> (its design page, its JSON), each made once for the two tests that read them."""
    made = {}

    def made_for(spec: str) -> tuple[str, dict]:
        if spec not in made:
            path = str(HOSTILE / spec)
            made[spec] = (_page(tmp_path_factory.mktemp("hostile"), "design", path)[1], _json("design", path))
        return made[spec]

    return made_for


@pytest.mark.parametrize("spec", sorted(p.name for p in HOSTILE.glob("*.yaml")))
def test_hostile_names_descriptions_and_comments_stay_text(hostile_pages, spec):
    """Markup in the spec (name, description, comments) is shown as the text it is, in the title,
    the figures' titles and the spec section; nothing of it becomes an element or an attribute."""
    path = HOSTILE / spec
    text, data = hostile_pages(spec)
    tree = _parse(text)
    _assert_self_contained(text, tree)
    _assert_accessible_figures(tree, 6)
    source = path.read_text(encoding="utf-8")
    assert _text(tree.find(f".//{XHTML}pre[@id='spec-text']")) == source
    name = data["name"]
    assert _text(tree.find(f".//{XHTML}h1")) == f"Design review: {name}"
    assert _text(tree.find(f".//{XHTML}head/{XHTML}title")) == f"Design review: {name}"
    # the name in the figure titles is drawn as glyphs; in the SVG markup it is only in escaped comments
    assert "<script" not in text and "<img" not in text and "onerror=" not in text.replace("onerror=alert", "")


def test_the_other_commands_write_valid_pages_with_their_verdict(tmp_path):
    """tune, simulate and identify: valid, self-contained, accessible, their verdict the command's."""
    cases = {
        "tune": ["tune", str(SPECS / "q08-free-gamma4.yaml")],
        "simulate": ["simulate", str(SPECS / "measured-drive.yaml"), "--reference", "100"],
    }
    for name, args in cases.items():
        code, text = _page(tmp_path, *args)
        tree = _parse(text)
        _assert_self_contained(text, tree)
        box = tree.find(f".//{XHTML}div[@data-all-met]")
        assert box.get("data-all-met") == str(code == 0).lower(), name
        assert len(tree.findall(f".//{XHTML}figure")) >= 1
        _assert_accessible_figures(tree, len(tree.findall(f".//{XHTML}figure")))
    result = runner.invoke(app, ["identify", str(SPECS / "drive-frf.csv"), "--with-lag", "--with-delay", "-f", "html"])
    assert result.exit_code == 0, result.output
    tree = _parse(result.stdout)
    _assert_self_contained(result.stdout, tree)
    _assert_accessible_figures(tree, 1)
    assert tree.find(f".//{XHTML}div[@data-all-met]").get("data-all-met") == "true"
    assert "plant:" in _text(tree.find(f".//{XHTML}pre[@id='spec-text']"))  # the identified spec


VARY_SECTIONS = ["verdict", "plant", "robustness", "worst-cases", "rows", "warnings", "spec"]
VARY_CASES = {
    # every drive meets the spec (it states no requirements): exit 0
    "met": ["measured-drive.yaml", "--param", "Jl=-20%:+20%", "--param", "delay_s=0:+100%", "--points", "3"],
    # the ideal plant meets the requirements everywhere, the drive as built with a longer delay does not
    "as-built": ["drive-as-built.yaml", "--param", "Jl=-20%:+20%", "--param", "delay_s=0:+300%", "--points", "3"],
    # normalized, an unstable drive among them, none meets phase_margin_min_deg
    "none": ["paper-q08.yaml", "--param", "q=-10%:+10%", "--points", "5"],
    # the sampled controller on each drive as built beside the continuous loops; the torque limit checked
    "sampled": ["measured-drive.yaml", "--param", "Jl=-20%:+20%", "--points", "3", "--sample-time", "1e-4"],
}


@pytest.fixture(scope="module")
def vary_pages(tmp_path_factory):
    """The vary pages of VARY_CASES, with their exit code and the JSON of the same run."""
    folder = tmp_path_factory.mktemp("vary-pages")
    out = {}
    for name, (spec, *args) in VARY_CASES.items():
        out[name] = (_page(folder, "vary", str(SPECS / spec), *args), _json("vary", str(SPECS / spec), *args))
    return out


def _loop_meets(row: dict, loop: str, limits: dict, data: dict | None = None) -> bool:
    """Whether one loop of a JSON row meets the spec, decided here from the row's own figures: stable,
    not degenerate (PM >= 1 deg, Ms and Mt <= 100, paper-independent rule of docs/conventions), each
    stated limit held, and the torque limit above the load step's peak motor torque (data: the JSON)."""
    if not row[f"{loop}_stable"]:
        return False
    pm, ms, mt = row[f"{loop}_phase_margin_deg"], row[f"{loop}_ms"], row[f"{loop}_mt"]
    if pm < 1 or ms > 100 or mt > 100:
        return False
    if data is not None and data["torque_max"] is not None:
        assert data["target"] is None  # the cases above state no target
        if not row[f"{loop}_load_step_torque_peak_nm"] < data["torque_max"]:
            return False
    checks = {
        "phase_margin_min_deg": lambda limit: pm >= limit,
        "ms_max": lambda limit: ms <= limit,
        "mt_max": lambda limit: mt <= limit,
    }
    assert set(limits) <= set(checks), limits  # the cases above state only these
    return all(checks[name](limit) for name, limit in limits.items())


def _expected_vary_cells(data: dict) -> dict:
    """(check, plant) -> the text of its cell, counted here from the JSON's rows and summary."""
    summary, rows, limits = data["summary"], data["rows"], data["requirements"]
    total = summary["rows"]

    def text(count: int) -> str:
        share = 100 * count / total
        return f"{count} of {total} ({share:.4g} %)"

    loops = {"ideal": "ideal", "as_built": "actual"} | ({"sampled": "sampled"} if data["sampled"] else {})
    meets = {loop: [_loop_meets(r, loop, limits, data) for r in rows] for loop in loops}
    every = sum(all(meets[loop][k] for loop in loops) for k in range(len(rows)))
    assert every == summary["met"] and len(rows) == total
    out = {("meets_spec", "both"): text(every)}
    for loop, plant in loops.items():
        out[("stable", plant)] = text(total - summary[f"unstable_{loop}"] - summary["invalid"])
        out[("meets_spec", plant)] = text(sum(meets[loop]))
    return out


@pytest.mark.parametrize("name", sorted(VARY_CASES))
def test_vary_page_is_valid_and_its_verdict_is_the_json_summary(vary_pages, name):
    """The page of a vary run: valid, self-contained, its two figures accessible, its sections in order;
    its verdict the summary's share met and the exit code's, each loop's share as its rows count it."""
    (code, text), data = vary_pages[name]
    assert code == (0 if data["all_met"] else 1)
    tree = _parse(text)
    _assert_self_contained(text, tree)
    _assert_accessible_figures(tree, 2)
    assert [s.get("id") for s in tree.findall(f".//{XHTML}main/{XHTML}section")] == VARY_SECTIONS
    ids = _ids(tree)
    assert len(ids) == len(set(ids))
    box = tree.find(f".//{XHTML}div[@data-all-met]")
    assert box.get("data-all-met") == str(data["all_met"]).lower()
    summary = data["summary"]
    share = f"{summary['met']} of {summary['rows']} drives ({100 * summary['share_met']:.4g} %)"
    headline = _text(tree.find(f".//{XHTML}p[@id='verdict-headline']"))
    assert headline.startswith("MET: " if data["all_met"] else "NOT MET: ") and share in headline
    cells = _verdict_cells(tree)
    expected = _expected_vary_cells(data)
    assert set(cells) == set(expected)
    for key, words in expected.items():
        flag, shown = cells[key]
        met = words.startswith(f"{summary['rows']} of ")
        assert (flag, shown) == (str(met).lower(), f"{words}: {'met' if met else 'not met'}"), key


@pytest.mark.parametrize("name", sorted(VARY_CASES))
def test_vary_page_worst_cases_are_the_summary_s_with_their_drive(vary_pages, name):
    """Each worst case of the summary, ideal and as built, is on the page with the row that gives it."""
    (_, text), data = vary_pages[name]
    table = _parse(text).find(f".//{XHTML}table[@id='worst-table']")
    shown = {cell.get("data-row") for cell in table.iter(f"{XHTML}td") if cell.get("data-row")}
    body = _text(table)
    for case in data["summary"]["worst"]:
        if case["value"] is None:
            continue
        assert f"{case['value']:.6g}" in body, case
        assert str(case["index"]) in shown
        changes = ", ".join(f"{n} {c:+.4g} %" for n, c in case["changes_pct"].items())
        assert f"row {case['index']}: {changes}" in body


def test_vary_page_names_the_failing_drives_in_its_warnings(vary_pages):
    (_, text), data = vary_pages["as-built"]
    warnings = _text(_parse(text).find(f".//{XHTML}section[@id='warnings']"))
    failing = [r for r in data["rows"] if not r["met"]]
    assert failing and all(r["failed"] in warnings for r in failing[:5])
    (_, text), _ = vary_pages["met"]
    assert _text(_parse(text).find(f".//{XHTML}section[@id='warnings']")).endswith("None.")


@pytest.mark.parametrize("name", sorted(VARY_CASES))
def test_vary_page_in_chromium(browser, vary_pages, name, tmp_path):
    (_, text), data = vary_pages[name]
    page = tmp_path / "vary.html"
    page.write_text(text, encoding="utf-8")
    shown = _render(browser, page)
    assert shown["errors"] == []
    assert shown["requests"] == [shown["url"]], "only the page itself is loaded"
    assert len(shown["figures"]) == 2 and all(w > 100 and h > 100 for w, h in shown["figures"]), shown["figures"]
    assert _not_blank(shown["screenshot"])
    assert shown["pdf"].startswith(b"%PDF")
    expected = _expected_vary_cells(data)
    rendered = {(check, plant): words for check, plant, _, words in shown["cells"]}
    assert set(rendered) == set(expected)
    for key, words in expected.items():
        assert rendered[key].startswith(words + ": "), (key, rendered[key])
    summary = data["summary"]
    assert f"{summary['met']} of {summary['rows']} drives" in shown["headline"]
    assert shown["headline"].startswith("MET:" if data["all_met"] else "NOT MET:")


@pytest.mark.parametrize("spec", sorted(p.name for p in HOSTILE.glob("*.yaml")))
def test_hostile_names_stay_text_on_the_vary_page(tmp_path, spec):
    """The markup of a spec's name, description and comments is text on the vary page too."""
    path = HOSTILE / spec
    field = "q" if "q:" in path.read_text(encoding="utf-8") else "Jm"
    _, text = _page(tmp_path, "vary", str(path), "--param", f"{field}=-5%:+5%", "--points", "2")
    tree = _parse(text)
    _assert_self_contained(text, tree)
    _assert_accessible_figures(tree, 2)
    assert _text(tree.find(f".//{XHTML}pre[@id='spec-text']")) == path.read_text(encoding="utf-8")
    name = _json("design", str(path))["name"]
    assert _text(tree.find(f".//{XHTML}h1")) == f"Robustness review: {name}"
    assert "<script" not in text and "<img" not in text


def test_html_is_refused_where_no_page_is_written(tmp_path):
    for args in (
        ["sweep-q", "--points", "3"],
        ["vary", str(SPECS / "acc-benchmark.yaml"), "--param", "k"],  # a loop spec: no page
        ["identify", str(SPECS / "drive-frf.csv"), "-o", str(tmp_path / "fit.html")],
    ):
        result = runner.invoke(app, [*args, "-f", "html"])
        assert result.exit_code == 2, args
        assert "html" in result.output
    assert not (tmp_path / "fit.html").exists()


# -- in a real browser ---------------------------------------------------------------------------
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-extensions",
    "--remote-debugging-pipe",
]


def _above_nine(fd: int) -> int:
    import fcntl

    moved = fcntl.fcntl(fd, fcntl.F_DUPFD_CLOEXEC, 10)
    os.close(fd)
    return moved


class DevTools:
    """A client of the DevTools protocol over --remote-debugging-pipe: JSON messages ended by NUL,
    written to the browser's fd 3 and read from its fd 4."""

    def __init__(self, profile: Path):
        # Every end above fd 9, so that the child's dup2 onto 3 and 4 neither clobbers an end it
        # still needs nor meets one already there (dup2(3, 3) would leave it close-on-exec).
        to_browser, self._commands = (_above_nine(fd) for fd in os.pipe())
        self._replies, from_browser = (_above_nine(fd) for fd in os.pipe())

        def pipes() -> None:  # in the child, before exec
            os.dup2(to_browser, 3)
            os.dup2(from_browser, 4)

        self.process = subprocess.Popen(
            [CHROMIUM, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", "about:blank"],
            preexec_fn=pipes,
            close_fds=False,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        os.close(to_browser)
        os.close(from_browser)
        self._buffer = b""
        self._next = 0
        self.events: list[dict] = []

    def _read(self, deadline: float) -> dict:
        while b"\0" not in self._buffer:
            left = deadline - time.monotonic()
            ready, _, _ = select.select([self._replies], [], [], max(left, 0))
            if not ready:
                raise TimeoutError("no answer from the browser")
            chunk = os.read(self._replies, 1 << 20)
            if not chunk:
                raise ConnectionError("the browser closed its pipe")
            self._buffer += chunk
        message, self._buffer = self._buffer.split(b"\0", 1)
        return json.loads(message)

    def call(self, method: str, session: str | None = None, timeout: float = 60.0, **params) -> dict:
        self._next += 1
        message = {"id": self._next, "method": method, "params": params}
        if session:
            message["sessionId"] = session
        os.write(self._commands, json.dumps(message).encode() + b"\0")
        deadline = time.monotonic() + timeout
        while True:
            reply = self._read(deadline)
            if reply.get("id") == self._next:
                assert "error" not in reply, reply
                return reply["result"]
            self.events.append(reply)

    def wait_for(self, method: str, timeout: float = 60.0) -> dict:
        deadline = time.monotonic() + timeout
        for event in self.events:
            if event.get("method") == method:
                return event
        while True:
            event = self._read(deadline)
            self.events.append(event)
            if event.get("method") == method:
                return event

    def close(self) -> None:
        try:
            self.call("Browser.close", timeout=10)
        except (TimeoutError, ConnectionError, OSError, AssertionError):
            pass
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        os.close(self._commands)
        os.close(self._replies)


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    if CHROMIUM is None:
        pytest.skip("chromium is not installed (.ci/run installs Debian's package)")
    client = DevTools(tmp_path_factory.mktemp("chromium-profile"))
    yield client
    client.close()


def _render(browser: DevTools, page: Path) -> dict:
    """Open the page in a new tab; the console errors, network requests, figure boxes, verdict
    cells, a screenshot and an A4 print, as the browser rendered them."""
    target = browser.call("Target.createTarget", url="about:blank")["targetId"]
    session = browser.call("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
    for domain in ("Page", "Runtime", "Log", "Network"):
        browser.call(f"{domain}.enable", session)
    browser.call(
        "Emulation.setDeviceMetricsOverride", session, width=1000, height=1400, deviceScaleFactor=1, mobile=False
    )
    browser.events.clear()
    url = page.resolve().as_uri()
    browser.call("Page.navigate", session, url=url)
    browser.wait_for("Page.loadEventFired")
    script = """JSON.stringify({
      figures: [...document.querySelectorAll('figure')].map(f => {
        const r = f.querySelector('svg').getBoundingClientRect(); return [r.width, r.height]; }),
      cells: [...document.querySelectorAll('#verdict-table td[data-check]')].map(c =>
        [c.dataset.check, c.dataset.plant, c.dataset.met, c.textContent]),
      headline: document.querySelector('#verdict-headline').textContent,
      title: document.title, scripts: document.scripts.length, images: document.images.length})"""
    found = json.loads(
        browser.call("Runtime.evaluate", session, expression=script, returnByValue=True)["result"]["value"]
    )
    shot = base64.b64decode(browser.call("Page.captureScreenshot", session, format="png")["data"])
    pdf = base64.b64decode(
        browser.call(
            "Page.printToPDF", session, paperWidth=8.27, paperHeight=11.69, printBackground=True, preferCSSPageSize=True
        )["data"]
    )
    events = [e for e in browser.events if e.get("sessionId") == session]
    browser.call("Target.closeTarget", targetId=target)
    errors = [
        e
        for e in events
        if e["method"] == "Runtime.exceptionThrown"
        or (e["method"] == "Runtime.consoleAPICalled" and e["params"]["type"] == "error")
        or (e["method"] == "Log.entryAdded" and e["params"]["entry"]["level"] == "error")
    ]
    requests = [e["params"]["request"]["url"] for e in events if e["method"] == "Network.requestWillBeSent"]
    return {**found, "errors": errors, "requests": requests, "url": url, "screenshot": shot, "pdf": pdf}


def _not_blank(png: bytes) -> bool:
    """More than 2 % of the pixels away from white, in more than 16 colours."""
    import numpy as np
    from PIL import Image

    with Image.open(io.BytesIO(png)) as image:
        pixels = np.asarray(image.convert("RGB")).reshape(-1, 3)
    inked = np.any(pixels < 235, axis=1).mean()
    return inked > 0.02 and len(np.unique(pixels[::7], axis=0)) > 16


@pytest.mark.parametrize("name", ["measured", "sampled"])
def test_design_page_in_chromium(browser, pages, name, tmp_path):
    (_, text), data = pages[name]
    page = tmp_path / "review.html"
    page.write_text(text, encoding="utf-8")
    shown = _render(browser, page)
    assert shown["errors"] == []
    assert shown["requests"] == [shown["url"]], "only the page itself is loaded"
    assert len(shown["figures"]) == 6 and all(w > 100 and h > 100 for w, h in shown["figures"]), shown["figures"]
    assert _not_blank(shown["screenshot"])
    assert shown["pdf"].startswith(b"%PDF")
    expected = _expected_verdicts(data)
    rendered = {(check, plant): (met, words) for check, plant, met, words in shown["cells"]}
    assert set(rendered) == set(expected)
    for key, met in expected.items():
        assert rendered[key][0] == str(met).lower() and rendered[key][1].endswith("not met") is (not met), key
    assert shown["headline"].startswith("MET:" if data["all_met"] else "NOT MET:")


@pytest.mark.parametrize("spec", sorted(p.name for p in HOSTILE.glob("*.yaml")))
def test_hostile_page_runs_nothing_in_chromium(browser, hostile_pages, tmp_path, spec):
    """The markup in the spec's name and description neither runs nor loads: the title stays the
    name as text, there is no script and no image, no console error and no request."""
    text, data = hostile_pages(spec)
    page = tmp_path / "hostile.html"
    page.write_text(text, encoding="utf-8")
    shown = _render(browser, page)
    name = data["name"]
    assert shown["title"] == f"Design review: {name}"
    assert (shown["scripts"], shown["images"]) == (0, 0)
    assert shown["errors"] == [] and shown["requests"] == [shown["url"]]
    assert len(shown["figures"]) == 6 and all(w > 100 and h > 100 for w, h in shown["figures"])


def test_every_figure_title_in_the_svg_is_escaped(tmp_path):
    """figure_svg: the caption becomes the SVG's aria-label and <title>, escaped; the SVGs' ids are
    prefixed, so that two figures of one page never share an id (matplotlib repeats them)."""
    from cdm_cli.plots.figures import new_figure
    from cdm_cli.plots.review import figure_svg

    def one(key):
        figure, axes = new_figure(figsize=(2, 2))
        axes.plot([0, 1], [0, 1])
        return figure_svg(figure, key, '</title></svg><script>"x"</script>')

    first, second = one("a"), one("b")
    tree = _parse(f"<!DOCTYPE html><html lang=en><head><title>t</title></head><body>{first}{second}</body></html>")
    svgs = tree.findall(f".//{SVG}svg")
    assert len(svgs) == 2 and not tree.findall(f".//{XHTML}script") and not tree.findall(f".//{SVG}script")
    assert [_text(s.find(f"{SVG}title")) for s in svgs] == ['</title></svg><script>"x"</script>'] * 2
    ids = _ids(tree)
    assert ids and len(ids) == len(set(ids))
    references = re.findall(r'(?:href="#|url\(#)([^")]+)', first + second)
    assert references and set(references) <= set(ids)
