"""crashrecon report: the page's content, its self-containment and its error messages.

The page is read with the standard library's HTML parser, so these tests see what a
browser would load: every attribute, every style sheet and script.  The real
browser test is tests/test_browser.py.
"""

from __future__ import annotations

import json
import re
from html.parser import HTMLParser
from pathlib import Path

import pytest
from conftest import posterior_record
from crashrecon.tools.cli import main
from crashrecon.tools.render.inputs import kind_of, load_records
from crashrecon.tools.render.report import exceedance_text, report_html

URL = re.compile(r"(?i)\b(https?|ftp):|//[a-z0-9.-]+\.[a-z]{2,}/")


class Page(HTMLParser):
    """Tags, attributes, the text of each element id, style and script bodies."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.tags: list[tuple[str, dict]] = []
        self.raw: list[str] = []  # style sheets and scripts
        self.text: list[str] = []
        self._in: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))
        self._in.append(tag)

    def handle_endtag(self, tag):
        if self._in and self._in[-1] == tag:
            self._in.pop()

    def handle_data(self, data):
        if self._in and self._in[-1] in ("style", "script"):
            self.raw.append(data)
        else:
            self.text.append(data)


def parse(html: str) -> Page:
    page = Page()
    page.feed(html)
    return page


@pytest.fixture(scope="module")
def full_report(report_inputs, tmp_path_factory) -> tuple[Path, str]:
    out = tmp_path_factory.mktemp("report") / "report.html"
    folders = [str(report_inputs[k]) for k in ("identify", "posterior", "replay")]
    assert main(["report", *folders, "--out", str(out)]) == 0
    return out, out.read_text(encoding="utf-8")


def test_report_fetches_nothing(full_report):
    """No http:/https: reference in any attribute, style sheet or script (nor anywhere in
    this page's text), and every src/href is a data URI or a fragment of the page, but for
    the link to the full-size corner plot: a relative path to posterior.png, which is there."""
    out, html = full_report
    page = parse(html)
    for tag, attrs in page.tags:
        for name, value in attrs.items():
            assert not URL.search(value or ""), f"<{tag} {name}={value[:80]!r}>"
            if name in ("src", "href", "poster", "srcset", "data", "action"):
                if tag == "a" and value.endswith("/posterior.png") and ":" not in value:
                    assert (out.parent / value).is_file(), value  # beside the records
                    continue
                assert value.startswith(("data:", "#")), f"<{tag} {name}={value[:80]!r}>"
    for body in page.raw:
        assert not URL.search(body), URL.search(body)
        assert "@import" not in body and "url(" not in body
    assert not URL.search(html), f"a URL in the page: {URL.search(html)}"
    assert {t for t, _ in page.tags}.isdisjoint({"iframe", "object", "embed"})
    assert all(attrs.get("rel") == "icon" for t, attrs in page.tags if t == "link")


def test_report_has_every_section_answer_first(full_report):
    _, html = full_report
    order = [m for m in re.findall(r'<section id="([^"]+)"', html)]
    assert order == ["the-answer", "warnings", "animation", "the-case", "method", "figures",
                     "provenance"]
    page = parse(html)
    ids = [attrs.get("id") for _, attrs in page.tags]
    assert ids.index("answer") < ids.index("player")
    assert "@media print" in html and "page-break-before: always" in html


def test_posterior_answer_shows_medians_intervals_and_probabilities(full_report, report_inputs):
    _, html = full_report
    posterior = json.loads((report_inputs["posterior"] / "posterior.json").read_text())
    answer = html[html.index('id="answer"'):html.index("</table>", html.index('id="answer"'))]
    v_a = posterior["parameters"]["V_A"]
    assert f"{v_a['median']:.2f}" in answer
    low, high = v_a["interval_90"]
    assert f"{low:.2f} &#8211; {high:.2f}" in answer
    assert "90 % interval" in answer
    assert ("P(<i>V</i><sub>A</sub> &gt; 13.89 m/s <small>(50.0 km/h)</small>) = <b>0.31</b>"
            in html)
    assert "The fit is good" in html  # 62 % of the draws admissible
    assert "Fixed, not inferred: crush stiffness of A <i>K</i><sub>A</sub> = 0 N/m" in html


def test_identify_answer_shows_point_and_evidence_set(full_report, report_inputs):
    _, html = full_report
    result = json.loads((report_inputs["identify"] / "result.json").read_text())
    assert "best point" in html and "evidence set" in html
    assert f"{result['parameters']['V_B']:.2f}" in html
    if result["cost"] > 1:  # twin.yaml's rest poses are placeholders: nothing admissible
        assert "Nothing is admissible" in html


def test_case_provenance_and_pictures(full_report, report_inputs):
    _, html = full_report
    result = json.loads((report_inputs["identify"] / "result.json").read_text())
    assert "The case: twin" in html and "synthetic lateral impact" in html
    assert "yaw inertia" in html and "1,900" in html  # A's, kg m2
    assert result["scenario_sha256"][:16] in html
    assert "crashrecon identify" in html and "crashrecon replay" in html
    assert "crashrecon report" in html and "crashrecon animate" in html
    images = [a for t, a in parse(html).tags if t == "img"]
    # reconstruction.png, replay.png, posterior.png, rest_cloud.png: all embedded
    assert len(images) == 4
    assert all(a["src"].startswith("data:image/png;base64,") for a in images)


def test_animation_data_is_in_the_page(full_report):
    _, html = full_report
    data = json.loads(re.search(r'<script type="application/json" id="motion-data">(.*?)'
                                r"</script>", html, re.S).group(1))
    assert data["t"][0] == pytest.approx(-0.5) and data["t"][-1] == pytest.approx(data["stop"])
    assert set(data["sides"]) == {"A", "B"}
    assert len(data["sides"]["A"]["x"]) == len(data["t"])
    assert "extrapolated backwards" in html


@pytest.mark.parametrize(("converged", "misfit", "noise_p", "expected"), [
    (False, False, 0.5, "The sampler did not converge"),
    (True, True, 0.0001, "The model does not reproduce the evidence"),
    # outside the paper's allowance, but by what the stated uncertainty allows: a warning
    (True, True, 0.5, "about what the stated measurement uncertainty allows"),
])
def test_posterior_warning_boxes(report_inputs, tmp_path, converged, misfit, noise_p, expected):
    identified = json.loads((report_inputs["identify"] / "result.json").read_text())
    path = tmp_path / "posterior.json"
    record = posterior_record(identified, converged=converged, misfit=misfit, noise_p=noise_p)
    path.write_text(json.dumps(record))
    html = report_html(load_records([str(path)]), report_command="crashrecon report x")
    assert expected in html
    assert 'class="box warning"' in html or 'class="box bad"' in html


def test_exceedance_keys_in_plain_words():
    assert exceedance_text("V_A>13.89", 0.734) == (
        "P(<i>V</i><sub>A</sub> &gt; 13.89 m/s <small>(50.0 km/h)</small>) = <b>0.73</b>")
    assert exceedance_text("something odd", 0.5) == "P(something odd) = <b>0.50</b>"


def test_kinds_by_keys_and_declared_kind(report_inputs):
    for kind, name in (("identify", "result.json"), ("replay", "replay.json"),
                       ("posterior", "posterior.json")):
        data = json.loads((report_inputs[kind] / name).read_text())
        assert kind_of(data, Path(name)) == kind
    assert kind_of({"kind": "posterior"}, Path("x.json")) == "posterior"
    assert kind_of({"schema": "crashrecon/replay@1"}, Path("x.json")) == "replay"
    assert kind_of({"kind": "identification", "parameters": {}}, Path("x.json")) == "identify"
    assert kind_of({"study": "cost", "rows": []}, Path("x.json")) == "sensitivity"


@pytest.mark.broken_outputs
@pytest.mark.parametrize(("content", "message"), [
    ({"kind": "calibration", "coverage": 0.9}, r"kind 'calibration' is not one"),
    ({"coverage": {"V_A": 0.9}, "ranks": []}, r"not a record 'crashrecon report' knows"),
    ([1, 2, 3], r"must hold a JSON object"),
])
def test_unknown_records_exit_2_naming_the_file(tmp_path, capsys, content, message):
    path = tmp_path / "input-calibration.json"
    path.write_text(json.dumps(content))
    assert main(["report", str(path), "--out", str(tmp_path / "r.html")]) == 2
    err = capsys.readouterr().err
    assert re.search(message, err) and str(path) in err
    assert not (tmp_path / "r.html").exists()


@pytest.mark.broken_outputs
def test_a_record_of_an_unexpected_shape_exits_2(report_inputs, tmp_path, capsys):
    record = json.loads((report_inputs["posterior"] / "posterior.json").read_text())
    record["parameters"]["V_A"]["interval_90"] = 3.0  # not a pair: shown as blank
    record["exceedance"] = ["V_A>13.89"]  # not an object
    path = tmp_path / "input-posterior.json"  # a broken input on purpose: no schema check
    path.write_text(json.dumps(record))
    assert main(["report", str(path), "--out", str(tmp_path / "r.html")]) == 2
    err = capsys.readouterr().err
    assert f"{path}: this posterior record has an unexpected shape for its answer" in err
    assert not (tmp_path / "r.html").exists()


@pytest.mark.broken_outputs
def test_bad_paths_exit_2(tmp_path, capsys):
    assert main(["report", str(tmp_path / "missing")]) == 2
    assert "no such file or folder" in capsys.readouterr().err
    (tmp_path / "input-calibration.json").write_text("{}")
    assert main(["report", str(tmp_path)]) == 2
    assert "no record 'crashrecon report' knows in this folder" in capsys.readouterr().err
    broken = tmp_path / "result.json"
    broken.write_text("{not json")
    assert main(["report", str(broken)]) == 2
    assert "not a valid JSON" in capsys.readouterr().err


def test_report_of_a_folder_defaults_to_report_html_inside(report_inputs, capsys):
    folder = report_inputs["replay"]
    assert main(["report", str(folder)]) == 0
    assert (folder / "report.html").is_file()
    assert "bytes" in capsys.readouterr().out


def test_sensitivity_record_alone_and_beside_identify(report_inputs, tmp_path):
    """sensitivity.json holds no scenario_document: the page still shows its table, says why
    nothing is animated, and takes the case from the identify record when given one."""
    result = report_inputs["identify"] / "result.json"
    study = tmp_path / "study"
    twin_yaml = Path(__file__).parent / "data" / "twin.yaml"
    assert main(["sensitivity", str(twin_yaml), "--param", "cg_x", "--vehicle", "A",
                 "--values=-50,50", "--from", str(result),
                 "--quiet", "--out", str(study)]) == 0
    alone = report_html(load_records([str(study)]), report_command="crashrecon report x")
    assert "Sensitivity to the mass properties" in alone and "+50 mm" in alone
    assert "No animation" in alone and "scenario_document" in alone
    assert "<title>twin: reconstruction report</title>" in alone
    both = report_html(load_records([str(report_inputs["identify"]), str(study)]),
                       report_command="crashrecon report x")
    assert 'id="player"' in both and "The case: twin" in both
    assert both.count("data:image/png;base64,") == 3  # reconstruction, rest_positions, cost


def test_the_terminal_says_when_stranded_walkers_were_moved(report_inputs):
    """The posterior's terminal summary names the warm-up moves and where the kept draws start."""
    from crashrecon.sim.scenario import load_scenario
    from crashrecon.tools.commands.posterior import terminal_summary

    identified = json.loads((report_inputs["identify"] / "result.json").read_text())
    record = posterior_record(identified)
    record["clusters"] = {"message": "the draws form one group (no separate clusters)"}
    scenario = load_scenario(identified["scenario"])
    assert "stranded" not in terminal_summary(scenario, record, Path("out"))
    record["diagnostics"].update(burn_in=1400, walkers_moved=[{"step": 1000, "walker": 3},
                                                              {"step": 1400, "walker": 5}])
    text = terminal_summary(scenario, record, Path("out"))
    assert ("warm-up: 2 stranded walker(s) moved next to the others (last at step 1400); the "
            "kept draws start after step 1400") in text
