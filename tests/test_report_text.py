"""The report reads like a report (issue 27, item 6), on real JARI 1 posteriors.

Two small runs of ``crashrecon posterior scenarios/jari1.yaml`` (the nested sampler and
emcee, budgets far too small to converge: about 10 s each, most of it the pictures) give
records of the real shape; the tests read the page's visible text as a browser shows it
(no tags, no style sheet or script) and require: no record key names nor exponent
notation, each warning once, the sampler named from the record, the priors in words, a
speeds figure with the measured V_A, and terminal intervals with the same decimals on
both ends.
"""

from __future__ import annotations

import copy
import json
import re
import shutil
from html.parser import HTMLParser
from pathlib import Path

import pytest
from crashrecon.sim.conditions import PARAMETER_NAMES
from crashrecon.sim.scenario import load_scenario
from crashrecon.tools.cli import main
from crashrecon.tools.commands.posterior import terminal_summary
from crashrecon.tools.render.inputs import load_records
from crashrecon.tools.render.quantities import fixed, parameter, plain
from crashrecon.tools.render.report import report_html, sampler_kind

ROOT = Path(__file__).resolve().parent.parent
JARI1 = ROOT / "scenarios" / "jari1.yaml"
RUNS = {
    "nested": ["--live-points", "22", "--walks", "5", "--max-runs", "2"],
    "emcee": ["--sampler", "emcee", "--walkers", "22", "--max-steps", "8", "--start-points",
              "32"],
}
# what must not show: record keys (dotted, or with their unit suffix) and exponents
KEY_NAMES = re.compile(r"\b(priors|sampler|diagnostics|options|uncertainty|settings|fit|impact)"
                       r"\.\w|\w_(m_s|kmh|N_s|J|sd_m|sd_deg)\b|\b(ess_kish|ess_min|r_hat_max|"
                       r"live_points|truncated_to_bounds|pdof_signed|kept_draws|burn_in|"
                       r"position_sd|yaw_sd|max_time|rest_speed|regularisation_speed|"
                       r"trace_every|dir_[AB]_deg|a_deg|omega_[AB])\b")
EXPONENT = re.compile(r"\d[eE][+-]?\d")


class Visible(HTMLParser):
    """The text a reader sees, by section id (script and style bodies left out)."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.sections: dict[str, list[str]] = {}
        self.codes: list[str] = []
        self.images: list[dict] = []
        self.links: list[str] = []
        self._section = "header"
        self._skip = 0

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "section":
            self._section = attrs.get("id", "?")
        if tag in ("script", "style"):
            self._skip += 1
        if "data-code" in attrs:
            self.codes.append(attrs["data-code"])
        if tag == "img":
            self.images.append({**attrs, "section": self._section})
        if tag == "a" and attrs.get("href"):
            self.links.append(attrs["href"])

    def handle_endtag(self, tag):
        if tag in ("script", "style"):
            self._skip -= 1

    def handle_data(self, data):
        if not self._skip:
            self.sections.setdefault(self._section, []).append(data)

    def text(self, *names: str, without: tuple[str, ...] = ()) -> str:
        keep = names or tuple(n for n in self.sections if n not in without)
        text = " ".join(" ".join(self.sections.get(n, [])) for n in keep)
        return re.sub(r"[ \t\n]+", " ", text)  # as a browser shows it (no-break spaces stay)


def visible(html: str) -> Visible:
    page = Visible()
    page.feed(html)
    return page


@pytest.fixture(scope="module")
def jari1(tmp_path_factory) -> dict[str, Path]:
    """Output folders of two small real posterior runs of JARI 1: sampler -> folder."""
    root = tmp_path_factory.mktemp("jari1")
    folders = {}
    for name, argv in RUNS.items():
        folders[name] = root / name
        assert main(["posterior", str(JARI1), *argv, "--draws", "300", "--workers", "1",
                     "--exceed", "V_A=13.89", "--quiet", "--out", str(folders[name])]) == 0
    return folders


def page_of(folder: Path, tmp: Path | None = None, record: dict | None = None) -> str:
    """The report of a folder, or of ``record`` written into a copy of it in ``tmp``."""
    if record is not None:
        assert tmp is not None
        copy_of = tmp / folder.name
        shutil.copytree(folder, copy_of, ignore=shutil.ignore_patterns("checkpoint"))
        (copy_of / "posterior.json").write_text(json.dumps(record), encoding="utf-8")
        folder = copy_of
    return report_html(load_records([str(folder)]), report_command="crashrecon report x")


def record_of(folder: Path) -> dict:
    return json.loads((folder / "posterior.json").read_text(encoding="utf-8"))


@pytest.mark.parametrize("sampler", sorted(RUNS))
def test_no_key_names_nor_exponents_in_the_visible_text(jari1, sampler):
    page = visible(page_of(jari1[sampler]))
    # the provenance shows command lines and hashes as they are; the case, the scenario's
    # own words
    text = page.text(without=("provenance",))
    assert not KEY_NAMES.findall(text), KEY_NAMES.findall(text)[:10]
    assert not EXPONENT.search(text), EXPONENT.findall(text)[:10]
    assert "priors." not in text and "sampler." not in text and "e+0" not in text
    assert "Method and settings" in text and "The priors" in text


@pytest.mark.parametrize("sampler", sorted(RUNS))
def test_each_warning_once(jari1, sampler):
    record = record_of(jari1[sampler])
    codes = [w["code"] for w in record["warnings"]]
    assert {"misfit", "not_converged"} <= set(codes)  # the budgets are far too small
    page = visible(page_of(jari1[sampler]))
    assert sorted(page.codes) == sorted(set(codes)), page.codes  # one box per code
    text = page.text()
    assert text.count("No posterior draw is within the admissible errors") + text.count(
        "does not reproduce the evidence") == 1
    assert text.count("The sampler did not converge") == 1
    assert record["fit"]["message"] not in text  # worded once, by the report
    for w in record["warnings"]:
        if w["code"] not in ("misfit", "not_converged"):
            assert text.count(w["message"]) == 1, w
    answer = page.text("the-answer")
    assert "carries" in answer and "Warnings" in answer  # referred to, not repeated


def test_the_same_warning_of_two_records_is_shown_once_naming_both(jari1, tmp_path):
    record = record_of(jari1["nested"])
    record["warnings"].append({"code": "scenario", "message": "a shared scenario warning",
                               "value": None})
    first = tmp_path / "first"
    first.mkdir()
    (first / "posterior.json").write_text(json.dumps(record), encoding="utf-8")
    second = tmp_path / "second"
    second.mkdir()
    (second / "posterior.json").write_text(json.dumps(record), encoding="utf-8")
    html = report_html(load_records([str(first), str(second)]),
                       report_command="crashrecon report x")
    page = visible(html)
    assert page.codes.count("scenario") == 1 and page.codes.count("misfit") == 1
    warnings = page.text("warnings")
    assert warnings.count("a shared scenario warning") == 1
    assert str(first / "posterior.json") in warnings and str(second / "posterior.json") in warnings


@pytest.mark.broken_outputs  # the importance and "slice" records are hand-made, not schema's
def test_the_method_names_the_sampler_that_made_the_draws(jari1, tmp_path):
    nested = visible(page_of(jari1["nested"])).text("method")
    assert "nested sampling" in nested and "dynesty" in nested and "live points" in nested
    assert "ensemble" not in nested and "emcee" not in nested
    emcee = visible(page_of(jari1["emcee"])).text("method")
    assert "ensemble MCMC" in emcee and "emcee" in emcee and "22 walkers" in emcee
    assert "nested sampling" not in emcee and "dynesty" not in emcee
    for text in (nested, emcee):
        assert "It did not converge" in text  # the verdict, in the same sentences
    record = record_of(jari1["nested"])
    importance = copy.deepcopy(record)
    importance["options"]["sampler"] = "importance"
    importance["diagnostics"]["sampler"] = "adaptive importance sampling (AMIS), 4 repeats"
    assert sampler_kind(importance)[0] == "importance"
    text = visible(page_of(jari1["nested"], tmp_path, importance)).text("method")
    assert "adaptive importance sampling" in text and "nested sampling" not in text
    other = copy.deepcopy(record)
    other["options"]["sampler"] = "slice"
    other["diagnostics"]["sampler"] = "slice"
    (tmp_path / "other").mkdir()
    text = visible(page_of(jari1["nested"], tmp_path / "other", other)).text("method")
    assert "made by slice" in text and "nested sampling" not in text


def test_the_priors_in_words_with_their_reasons(jari1, tmp_path):
    text = visible(page_of(jari1["nested"])).text("method")
    assert "uniform from 5 to 35 m/s" in text  # V_A, V_B: the scenario's bounds
    assert "normal, mean 47, sd 3, truncated to [17, 77] deg" in text  # dir_A
    assert "scenario bounds" in text and "stated in the scenario" in text
    assert "sd 0.50\xa0m in each position coordinate and 8.5\xa0deg in yaw" in text
    assert "in steps of 1 ms, for at most 30 s" in text
    record = record_of(jari1["nested"])
    record["priors"]["V_A"]["source"] = "the test protocol's speed range"
    text = visible(page_of(jari1["nested"], tmp_path, record)).text("method")
    assert "the test protocol's speed range" in text


def test_the_impact_in_plain_units(jari1):
    record = record_of(jari1["nested"])
    text = visible(page_of(jari1["nested"])).text("the-answer")
    impulse, energy = record["impact"]["impulse_N_s"], record["impact"]["energy_lost_J"]
    assert fixed(impulse["median"], 0) in text and "," in fixed(impulse["median"], 0)
    assert fixed(energy["median"] / 1e3, 1) in text and "kJ" in text
    dv = record["impact"]["delta_v_A_m_s"]
    assert f"{dv['interval_90'][0]:.2f} – {dv['interval_90'][1]:.2f}" in text
    assert "change of velocity of A (delta-V)" in text and "o'clock" in text


def test_the_speeds_figure_and_the_corner_thumbnail(jari1, tmp_path):
    folder = jari1["nested"]
    page = visible(page_of(folder))
    figures = [i for i in page.images if i["section"] == "figures"]
    alts = [i["alt"] for i in figures]
    speeds = next(a for a in alts if a.startswith("The speeds of the posterior draws"))
    assert "measured" in speeds and "13.90" in speeds  # JARI 1's V_A from the test
    assert alts.index(speeds) < next(k for k, a in enumerate(alts) if "Corner plot" in a)
    assert all(i["src"].startswith("data:image/png;base64,") for i in figures)
    assert "posterior.png" in page.links  # the thumbnail opens the full-size file beside it
    record = record_of(folder)
    del record["scenario_document"]["reference"]  # no measured value: no marker
    alts = [i["alt"] for i in visible(page_of(folder, tmp_path, record)).images]
    speeds = next(a for a in alts if a.startswith("The speeds of the posterior draws"))
    assert "measured" not in speeds


def test_terminal_intervals_have_equal_decimals(jari1):
    scenario = load_scenario(JARI1)
    for folder in jari1.values():
        text = terminal_summary(scenario, record_of(folder), folder)
        rows = [line for line in text.splitlines() if line.split()[:1]
                and line.split()[0] in PARAMETER_NAMES and "(fixed)" not in line]
        assert len(rows) == 11
        for line in rows:
            name, median, low, dash, high = line.split()[:5]
            assert dash == "-", line
            ends = {len(v.partition(".")[2]) for v in (low, high)}
            assert len(ends) == 1, line  # both ends alike
            # never finer than the unit's decimals (coarser where the Monte Carlo error says)
            assert max(ends | {len(median.partition(".")[2])}) <= parameter(name).decimals, line
        assert "see the warning below" in text  # the misfit's message is printed once, below
    record = record_of(jari1["nested"])
    record["parameters"]["V_A"].update(median=10.5, interval_90=[8.794, 12.9],
                                       mc_se={"median": 0.012, "interval_90": [0.04, 0.06]})
    text = terminal_summary(scenario, record, Path("out"))
    assert re.search(r"^V_A\s+10\.50\s+8\.79 - 12\.90\s+m/s.*0\.012$", text, re.M), text
    # a Monte Carlo error of 0.3 m/s allows one decimal; the coarser end decides both ends
    record["parameters"]["V_A"].update(mc_se={"median": 0.3, "interval_90": [0.3, 0.04]})
    text = terminal_summary(scenario, record, Path("out"))
    assert re.search(r"^V_A\s+10\.5\s+8\.8 - 12\.9\s+m/s.*0\.3$", text, re.M), text


def test_quantities_never_print_an_exponent():
    assert plain(1e-3) == "0.001" and plain(35.0) == "35" and plain(-30) == "-30"
    assert fixed(123456.789, 0) == "123,457" and fixed(-0.0004, 3) == "0.000"
    q = parameter("V_A")
    assert q.interval(8.794, 12.9) == "8.79 – 12.90"
    assert "e" not in parameter("K_A").text(1.5e6)  # 1,500,000
