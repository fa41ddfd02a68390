"""One self-contained HTML page per reconstruction: the answer first, then how it was found.

Everything is inside the file: the style sheet, the pictures (PNG data URIs), the
animation (inline SVG and a small script); nothing is fetched, so the page opens
with no network and prints (one section per page).  The one link out of the page is
to the full-size corner plot, posterior.png, beside the records.

It reads like a report: every quantity by its plain name, unit and fixed decimals
(``tools.render.quantities``, shared with the terminal), the method in sentences, and
each warning once, in the Warnings section, referred to where it applies.
"""

from __future__ import annotations

import base64
import csv
import io
import json
import math
import os
import re
import shlex
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from html import escape
from importlib import resources
from pathlib import Path

from crashrecon.sim.conditions import PARAMETER_NAMES
from crashrecon.sim.scenario import SIDES, Scenario
from crashrecon.tools.output import UsageError
from crashrecon.tools.records import vehicle_record
from crashrecon.tools.render.inputs import Record
from crashrecon.tools.render.motion import (
    MOTION_PREFERENCE,
    Motion,
    conditions,
    scenario_of,
    simulate_motion,
)
from crashrecon.tools.render.player import PLAYER_SCRIPT, player_html
from crashrecon.tools.render.pre_impact_report import before_the_impact
from crashrecon.tools.render.quantities import (
    INTEGRATORS,
    KMH,
    SETTINGS,
    UNCERTAINTY,
    UNIT_DECIMALS,
    decimals_for,
    error_places,
    fixed,
    impact_quantity,
    is_number,
    parameter,
    plain,
)

STYLE = resources.files("crashrecon.tools.render").joinpath("report.css").read_text("utf-8")
PLAYER_FPS = 25.0  # [1/s] frames of crash time per second in the page's player
ADMISSIBLE_COST = 1.0  # [-] eq. (6): both vehicles within the admissible errors
R_HAT_MAX = 1.01  # [-] docs/posterior.md: converged when R-hat <= 1.01 ...
ESS_MIN = 400  # [-] ... and ESS >= 400 per parameter
FIGURE_DPI = 100  # [1/in] of the figures the report draws itself (10 in wide: 1000 px)
DASH = "&#8212;"


# ---- formatting -------------------------------------------------------------------------------


def minus(text: str) -> str:
    """A number's text with a real minus sign."""
    return text.replace("-", "&#8722;")


def number(value: object, unit: str = "-") -> str:
    """A number as a person reads it: fixed decimals by unit (``quantities.UNIT_DECIMALS``),
    else by magnitude; thousands separators, never an exponent."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return escape(str(value)) if value is not None else DASH
    if isinstance(value, int):  # seeds, sizes: every digit
        return minus(str(value))
    if not math.isfinite(value):
        return DASH
    places = 0 if unit == "count" else UNIT_DECIMALS.get(unit)
    return minus(fixed(value, decimals_for(value) if places is None else places))


def count(value: object) -> str:
    """A count with thousands separators (ints, or floats such as an ESS)."""
    return f"{round(value):,}" if is_number(value) else DASH


def typed(value: object) -> str:
    """A value as the scenario states it (bounds, a prior's mean): no trailing zeros."""
    return minus(escape(plain(value)))


def seconds(value: object) -> str:
    if not is_number(value):
        return DASH
    return f"{value:.1f} s" if value < 120 else f"{value / 60:.1f} min"


def with_kmh(value: object, unit: str) -> str:
    text = number(value, unit)
    if unit == "m/s" and is_number(value):
        text += f" <small>({value * KMH:.1f} km/h)</small>"
    return text


def speed(value: object, unit: str) -> str:
    """A value with its unit, and km/h after a speed: '13.90 m/s (50.0 km/h)'."""
    text = number(value, unit) + unit_words(unit)
    if unit == "m/s" and is_number(value):
        text += f" <small>({value * KMH:.1f} km/h)</small>"
    return text


def unit_of(name: str) -> str:
    return parameter(name).unit


def unit_words(unit: str) -> str:
    return "" if unit in ("-", "") else f" {escape(unit)}"


def plural(n: object, word: str, many: str | None = None) -> str:
    return f"{count(n)} {word if n == 1 else (many or word + 's')}"


def ordinal(n: int) -> str:
    suffix = "th" if 10 <= n % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(n % 10, "th")
    return f"{n}{suffix}"


def name_html(name: str) -> str:
    """A parameter by its plain name and symbol: 'speed of A before the impact V_A'."""
    q = parameter(name)
    return f"{escape(q.name)} {q.symbol_html}"


def table(head: Iterable[str], rows: Iterable[Iterable[str]], *, cls: str = "",
          ident: str = "") -> str:  # fmt: skip
    """An HTML table; cells are HTML already (escape text before)."""
    attrs = (f' class="{cls}"' if cls else "") + (f' id="{ident}"' if ident else "")
    head_html = "".join(f"<th>{h}</th>" for h in head)
    body = "".join("<tr>" + "".join(_cell(c) for c in row) + "</tr>" for row in rows)
    return f"<table{attrs}><thead><tr>{head_html}</tr></thead><tbody>{body}</tbody></table>"


def _cell(html: str) -> str:
    numeric = bool(re.match(r"^(&#8722;|-)?[0-9.]", html)) or html.startswith(DASH)
    return f'<td class="num">{html}</td>' if numeric else f"<td>{html}</td>"


def box(kind: str, paragraphs: Iterable[str], attrs: str = "") -> str:
    return f'<div class="box {kind}"{attrs}>' + "".join(
        f"<p>{p}</p>" for p in paragraphs if p) + "</div>"  # fmt: skip


def section(ident: str, title: str, body: str) -> str:
    return f'<section id="{ident}"><h2>{escape(title)}</h2>{body}</section>'


def command_line(data: Mapping) -> str:
    line = data.get("command_line")
    if isinstance(line, list) and all(isinstance(a, str) for a in line):
        return shlex.join(line)
    return "(not recorded)"


def mapping(value: object) -> Mapping:
    return value if isinstance(value, Mapping) else {}


# ---- warnings: each once, in one place --------------------------------------------------------

TITLES_OF_CODES = {
    "not_converged": "The sampler did not converge",
    "misfit": "No draw within the admissible errors",
    "clusters": "Two separate groups of draws",
    "cost_above_admissible": "Outside the admissible errors",
    "near_bound": "Near a search bound",
    "yaw_rate": "A large yaw rate before the impact",
    "sideslip": "A large sideslip before the impact",
    "impulse_ratio": "An impulse ratio above 1",
    "inconsistent": "Not physically consistent",
    "outside_bounds": "Outside the scenario's bounds",
    "not_at_rest": "Still moving at the time cap",
    "scenario": "The scenario file",
    "momentum": "The momentum estimate",
    "partial": "A partial result",
    "scenario_files": "Records of different scenario files",
}  # fmt: skip


@dataclass
class PageWarning:
    """One warning as the page shows it: ``code`` (the record's, or the report's own),
    ``kind`` the box ("warning" or "bad"), ``html`` its text, ``records`` where it is from."""

    code: str
    kind: str
    html: str
    value: object = None  # the number it is about, as the record's warnings carry it
    records: list[Record] = field(default_factory=list)
    ident: str = ""

    @property
    def title(self) -> str:
        return TITLES_OF_CODES.get(self.code, self.code.replace("_", " ").capitalize())

    @property
    def key(self) -> tuple[str, str]:
        """The same warning: the same code about the same number (the identification's cost
        and a sensitivity study's reference cost, say), else the same code and text."""
        if is_number(self.value):
            return (self.code, repr(float(self.value)))
        return (self.code, re.sub(r"\s+", " ", self.html).strip())


def recorded_warnings(data: Mapping, covered: Iterable[str] = ()) -> list[PageWarning]:
    """The record's ``warnings`` list, less the codes the report words itself."""
    skip = set(covered)
    found = []
    for w in data.get("warnings") or []:
        if isinstance(w, Mapping) and str(w.get("code", "warning")) not in skip:
            found.append(PageWarning(str(w.get("code", "warning")), "warning",
                                     escape(str(w.get("message", "")).strip()),
                                     w.get("value")))  # fmt: skip
    return found


def posterior_warnings(record: Record) -> list[PageWarning]:
    """The fit and the convergence in plain words, then the record's other warnings."""
    data = record.data
    fit, diag = mapping(data.get("fit")), mapping(data.get("diagnostics"))
    fraction = fit.get("fraction_admissible")
    best = fit.get("best_cost")
    noise = mapping(fit.get("error_model_check"))
    found = []
    if fit.get("misfit") and noise.get("consistent"):
        found.append(PageWarning("misfit", "warning", (
            "<b>No posterior draw is within the admissible errors</b> (best cost "
            f"{number(best, 'cost')}, where &#8804; {ADMISSIBLE_COST:g} is the paper's allowance), "
            "but "
            "the best draw misses the measured rest poses by about what the stated measurement "
            f"uncertainty allows (chi-square {number(noise.get('chi2_best'), 'chi2')} on 6, "
            f"p = {number(noise.get('p_value'), 'p')}): read the intervals with that allowance "
            "in mind."), best))  # fmt: skip
    elif fit.get("misfit") or (is_number(fraction) and fraction <= 0):
        found.append(PageWarning("misfit", "bad", (
            "<b>The model does not reproduce the evidence.</b> No posterior draw puts both "
            f"vehicles within the admissible errors (best cost {number(best, 'cost')}, where "
            f"&#8804; {ADMISSIBLE_COST:g} is needed). The data, the reading of the data or the "
            "model is wrong; the intervals describe the best the model can do, not the "
            "crash."), best))  # fmt: skip
    if diag.get("converged") is False:
        kind, _ = sampler_kind(data)
        more = {"nested": "add runs (<code>--resume --max-runs</code> with a larger number)",
                "emcee": "extend the chain (<code>--resume --max-steps</code> with a larger "
                         "number)"}.get(kind, "sample longer")  # fmt: skip
        found.append(PageWarning("not_converged", "warning", (
            "<b>The sampler did not converge</b>: the intervals are not reliable yet. "
            f"Largest R-hat {number(diag.get('r_hat_max'))} (needs &#8804; {R_HAT_MAX}), "
            f"smallest effective sample size {count(diag.get('ess_min'))} (needs &#8805; "
            f"{ESS_MIN}); {more}."), diag.get("r_hat_max")))  # fmt: skip
    return found + recorded_warnings(data, covered=[w.code for w in found])


def identify_warnings(record: Record) -> list[PageWarning]:
    data = record.data
    found = []
    if data.get("partial"):
        found.append(PageWarning("partial", "warning", (
            "<b>Partial result:</b> the run was stopped "
            f"({escape(str(data.get('interrupted_by') or 'early'))}) before it finished.")))
    cost = data.get("cost")
    if data.get("parameters") is not None and not (is_number(cost) and cost <= ADMISSIBLE_COST):
        found.append(PageWarning("cost_above_admissible", "bad", (
            "<b>Nothing is admissible:</b> the best case misses the measured rest positions "
            f"(cost {number(cost, 'cost')} &gt; {ADMISSIBLE_COST:g}). The data, the reading of "
            "the data or the model is wrong."), cost))  # fmt: skip
    return found + recorded_warnings(data, covered=[w.code for w in found])


def record_warnings(record: Record) -> list[PageWarning]:
    if record.kind == "posterior":
        return posterior_warnings(record)
    if record.kind == "identify":
        return identify_warnings(record)
    return recorded_warnings(record.data)


def gather_warnings(
    records: list[Record],
) -> tuple[list[PageWarning], dict[int, list[PageWarning]]]:
    """Every warning once (same code and text: one entry naming every record it is from),
    the failures first; and each record's warnings, to refer to them beside its answer."""
    unique: dict[tuple[str, str], PageWarning] = {}
    by_record: dict[int, list[PageWarning]] = {}
    shas = {str(r.data["scenario_sha256"]) for r in records if r.data.get("scenario_sha256")}
    extra = []
    if len(shas) > 1:
        extra.append(PageWarning("scenario_files", "warning", (
            "<b>The records come from different scenario files</b> (SHA-256 "
            f"{', '.join(sorted(s[:12] for s in shas))}); the case shown is the first "
            "record's."), records=list(records)))  # fmt: skip
    for k, record in enumerate(records):
        for w in rendered(record, "warnings", record_warnings):
            kept = unique.setdefault(w.key, w)
            if record not in kept.records:
                kept.records.append(record)
            by_record.setdefault(k, [])
            if kept not in by_record[k]:
                by_record[k].append(kept)
    ordered = sorted(unique.values(), key=lambda w: w.kind != "bad") + extra
    for n, w in enumerate(ordered, 1):
        w.ident = f"warning-{n}"
    return ordered, by_record


def warnings_section(warnings: list[PageWarning], records: list[Record]) -> str:
    if not warnings:
        return section("warnings", "Warnings", "<p>None: no record carries a warning.</p>")
    parts = [f"<p>{plural(len(warnings), 'warning')}, each once"
             + (" (with the records it comes from)" if len(records) > 1 else "") + ".</p>"]
    for w in warnings:
        origin = ""
        if len(records) > 1:
            origin = "From " + ", ".join(f"<code>{escape(str(r.path))}</code>"
                                         for r in w.records) + "."  # fmt: skip
        text = w.html if w.html.startswith("<b>") else f"<b>{escape(w.title)}:</b> {w.html}"
        parts.append(box(w.kind, [text, origin],
                         f' id="{w.ident}" data-code="{escape(w.code)}"'))  # fmt: skip
    return section("warnings", "Warnings", "".join(parts))


def see_warnings(record: Record, warnings: list[PageWarning]) -> str:
    if not warnings:
        return ""
    links = ", ".join(f'<a href="#{w.ident}">{escape(w.title.lower())}</a>' for w in warnings)
    return (f'<p class="see">&#9888; This {escape(record.kind)} record carries '
            f"{plural(len(warnings), 'warning')}: {links} (in "
            '<a href="#warnings">Warnings</a>).</p>')


# ---- the answer -------------------------------------------------------------------------------

EXCEEDANCE = re.compile(r"^\s*(\w+)\s*(>=|<=|>|<)\s*([-+0-9.eE]+)\s*$")


def exceedance_text(key: str, probability: object, error: object = None) -> str:
    """``P(V_A > 13.89 m/s) = 0.82``, to the precision its Monte Carlo ``error`` allows."""
    match = EXCEEDANCE.match(key)
    if match:
        name, op, raw = match.groups()
        q = parameter(name)
        threshold = float(raw)
        shown = f"{q.symbol_html} {escape(op)} {number(threshold, q.unit)}{unit_words(q.unit)}"
        if q.unit == "m/s":
            shown += f" <small>({threshold * KMH:.1f} km/h)</small>"
    else:
        shown = escape(key)
    if is_number(probability) and is_number(error) and error > 0:
        places = min(error_places(error), 4)
        return (f"P({shown}) = <b>{probability:.{places}f}</b> <small>(Monte Carlo error "
                f"{fixed(error, places)})</small>")
    if is_number(probability):
        return f"P({shown}) = <b>{probability:.2f}</b>"
    return f"P({shown}) = {number(probability)}"


def interval(entry: Mapping, key: str = "interval_90") -> tuple[object, object]:
    """(low, high) of an interval entry, or two blanks when it is not a pair."""
    pair = entry.get(key)
    return (pair[0], pair[1]) if isinstance(pair, list) and len(pair) == 2 else (None, None)


def rendered(record: Record, what: str, build: Callable[..., object], **options):
    """``build(record, **options)``, a record of an unexpected shape a ``UsageError``."""
    try:
        return build(record, **options)
    except (AttributeError, KeyError, TypeError, ValueError, IndexError) as exc:
        raise UsageError(f"{record.path}: this {record.kind} record has an unexpected shape "
                         f"for its {what} ({type(exc).__name__}: {exc})") from None


def measured_values(data: Mapping) -> dict[str, float]:
    """The measured values the scenario states (its ``reference``: e.g. JARI 1's V_A from the
    test), by parameter name; none when it states none."""
    reference = mapping(mapping(data.get("scenario_document")).get("reference"))
    return {name: float(value) for name, value in reference.items()
            if name in PARAMETER_NAMES and is_number(value)}  # fmt: skip


def posterior_answer(record: Record, *, ident: str) -> str:
    data = record.data
    params = data.get("parameters") or {}
    rows, fixed_ones = [], []
    for name, entry in params.items():
        if not isinstance(entry, Mapping):
            continue
        q = parameter(name)
        if "median" not in entry:
            fixed_ones.append(f"{name_html(name)} = {number(entry.get('value'), q.unit)}"
                              f"{unit_words(q.unit)}")  # fmt: skip
            continue
        low, high = interval(entry)
        errors = mapping(entry.get("mc_se"))
        median = entry.get("median")
        shown = minus(q.text(median, places=q.places_allowed(median,
                                                             errors=[errors.get("median")])))
        if q.unit == "m/s" and is_number(median):
            shown += f" <small>({median * KMH:.1f} km/h)</small>"
        ends = errors.get("interval_90")
        span = minus(q.interval(low, high, sep=" &#8211; ", places=q.places_allowed(
            low, high, errors=ends if isinstance(ends, list) else ())))
        rows.append((escape(q.name), q.symbol_html, shown, span, escape(q.unit),
                     number(entry.get("ess"), "count"), number(entry.get("r_hat")),
                     minus(q.error_text(errors.get("median")))))  # fmt: skip
    html = [table(("unknown", "", "median", "90 % interval", "unit", "ESS", "R-hat", "MC error"),
                  rows, cls="answer", ident=ident),
            '<p class="note">ESS: effective sample size of the draws; R-hat: agreement of '
            "independent chains or runs (1 is perfect); MC error: the Monte Carlo standard "
            "error of the median, the amount another seed would move it (measured from the "
            "sampler's independent runs). Each figure is shown no finer than its Monte Carlo "
            "error allows.</p>"]  # fmt: skip
    if fixed_ones:
        html.append(f"<p>Fixed, not inferred: {'; '.join(fixed_ones)}.</p>")
    measured = []
    for name, value in measured_values(data).items():
        entry = params.get(name)
        if not isinstance(entry, Mapping) or "median" not in entry:
            continue
        q = parameter(name)
        low, high = interval(entry)
        where = ("inside" if is_number(low) and is_number(high) and low <= value <= high
                 else "outside")  # fmt: skip
        measured.append(f"{name_html(name)} {speed(value, q.unit)}, {where} the 90 % "
                        "interval")  # fmt: skip
    if measured:
        html.append(f"<p>Measured (the scenario's reference values, not used in the fit): "
                    f"{'; '.join(measured)}.</p>")
    exceedance = data.get("exceedance") or {}
    if exceedance:
        errors = mapping(data.get("exceedance_mc_se"))
        items = "".join(f"<li>{exceedance_text(k, v, errors.get(k))}</li>"
                        for k, v in exceedance.items())
        html.append(f"<h3>Probabilities asked for</h3><ul>{items}</ul>")
    impact = data.get("impact")
    if isinstance(impact, Mapping) and impact:
        html.append("<h3>The impact</h3>" + impact_table(impact))
    evidence = data.get("evidence")
    if isinstance(evidence, list) and evidence:  # the scenario's evidence: section
        from crashrecon.tools.render.evidence_section import evidence_html

        html.append("<h3>The evidence beside the rest poses</h3>" + evidence_html(evidence, table))
    html.append(posterior_fit(data))
    return "".join(html)


def impact_table(impact: Mapping) -> str:
    """The impact quantities over the draws: plain names, units, one precision each; a speed
    in m/s with its km/h, the PDOF with its clock."""
    rows, notes = [], []
    pdof = False
    for key, entry in impact.items():
        if key == "pdof_convention":
            continue  # worded below, without the record's key names
        if isinstance(entry, str):  # another convention: a note, not a row
            notes.append(f'<p class="note">{escape(entry)}</p>')
            continue
        if key.endswith("_kmh") and f"{key[:-4]}_m_s" in impact:
            continue  # shown beside the m/s row
        q = impact_quantity(key)
        if entry is None:
            why = " (no crush data)" if key.startswith("ees_") else ""
            rows.append((escape(q.name), f"not determined{why}", "", ""))
            continue
        if not isinstance(entry, Mapping):
            rows.append((escape(q.name), minus(q.text(entry)), "", escape(q.unit)))
            continue
        low, high = interval(entry)
        median = minus(q.text(entry.get("median")))
        span = minus(q.interval(low, high, sep=" &#8211; "))
        if q.unit == "m/s":
            kmh = impact.get(f"{key[:-4]}_kmh")
            kmh = kmh if isinstance(kmh, Mapping) else {}
            k_low, k_high = interval(kmh)
            if is_number(kmh.get("median")):
                median += f" <small>({kmh['median']:.1f} km/h)</small>"
            if is_number(k_low) and is_number(k_high):
                span += f" <small>({minus(f'{k_low:.1f} – {k_high:.1f}')} km/h)</small>"
        if key.startswith("pdof_signed_"):
            pdof = True
            clock = entry.get("median_clock")
            if isinstance(clock, int):
                median += f" <small>({clock} o'clock)</small>"
        rows.append((escape(q.name), median, span, escape(q.unit)))
    if pdof:
        notes.insert(0, '<p class="note">PDOF: the direction the impact force on the vehicle '
                     "comes from, in degrees clockwise from straight ahead seen from above (0 "
                     "head-on, 90 from the right, negative from the left); the clock says the "
                     "same (12 head-on, 3 from the right).</p>")  # fmt: skip
    return table(("quantity", "median", "90 % interval", "unit"), rows) + "".join(notes)


def posterior_fit(data: Mapping) -> str:
    """A good fit in plain words (a failed one is a warning, in the Warnings section)."""
    fit = mapping(data.get("fit"))
    fraction = fit.get("fraction_admissible")
    if fit.get("misfit") or not is_number(fraction) or fraction <= 0:
        return ""
    headline = ("The fit is good:" if fraction >= 0.5 else
                "The model fits, but only in part of the posterior:")  # fmt: skip
    return box("good", [
        f"<b>{headline}</b> {100 * fraction:.0f} % of the posterior draws put both vehicles "
        f"within the admissible errors (best cost {number(fit.get('best_cost'), 'cost')}, "
        f"median cost {number(fit.get('median_cost'), 'cost')}; a cost &#8804; "
        f"{ADMISSIBLE_COST:g} means within them)."])  # fmt: skip


def identify_answer(record: Record, *, ident: str) -> str:
    data = record.data
    if data.get("parameters") is None:
        return box("bad", [f"<b>No reconstruction:</b> {escape(str(data.get('message', '')))}"])
    params, bounds = data["parameters"], data.get("bounds") or {}
    evidence = data.get("evidence_set") or {}
    ranges = evidence.get("ranges") or {}
    rows = []
    for name in PARAMETER_NAMES:
        q = parameter(name)
        lo, hi = (bounds.get(name) or [None, None])[:2]
        is_fixed = lo is not None and lo == hi
        span = ranges.get(name)
        shown = "fixed" if is_fixed else ("none" if not span else
                f"{number(span['min'], q.unit)} &#8211; {number(span['max'], q.unit)}")  # fmt: skip
        rows.append((escape(q.name), q.symbol_html, with_kmh(params.get(name), q.unit), shown,
                     f"{typed(lo)} (fixed)" if is_fixed else
                     f"{typed(lo)} &#8211; {typed(hi)}", escape(q.unit)))  # fmt: skip
    count_ = evidence.get("count", 0)
    cost = data.get("cost")
    html = [table(("unknown", "", "best point", "evidence set", "search bounds", "unit"), rows,
                  cls="answer", ident=ident),
            f"<p>The <b>evidence set</b> is the range of each parameter over the "
            f"{count(count_)} evaluated cases with cost &#8804; {ADMISSIBLE_COST:g} (both rest "
            "positions within the admissible errors): every value inside it fits the evidence "
            "about as well as the best point does.</p>"]  # fmt: skip
    if is_number(cost) and cost <= ADMISSIBLE_COST:
        html.append(box("good", [f"<b>The fit is good:</b> the best case puts both vehicles "
                                 "within the admissible errors (cost "
                                 f"{number(cost, 'cost')} &#8804; {ADMISSIBLE_COST:g})."]))
    return "".join(html)


def replay_answer(record: Record, *, ident: str) -> str:
    data = record.data
    params = data.get("parameters") or {}
    rows = [(escape(parameter(n).name), parameter(n).symbol_html,
             with_kmh(params.get(n), unit_of(n)), escape(unit_of(n)))
            for n in PARAMETER_NAMES]  # fmt: skip
    cost = data.get("cost")
    verdict = "within" if is_number(cost) and cost <= ADMISSIBLE_COST else "outside"
    return (table(("parameter", "", "value", "unit"), rows, cls="answer", ident=ident)
            + f"<p>These given conditions put the vehicles {verdict} the admissible errors "
            f"(cost {number(cost, 'cost')}).</p>")  # fmt: skip


SENSITIVITY_PARAMETERS = {"cg_x": "the lengthwise CG position",
                          "cg_y": "the lateral CG position",
                          "yaw_inertia": "the yaw inertia"}  # fmt: skip
PHASES = {"both": "in the impact and in the run-out", "pre": "in the impact only",
          "post": "in the run-out only"}  # fmt: skip


def sensitivity_answer(record: Record, *, ident: str) -> str:
    data = record.data
    unit = escape(str(data.get("unit", "")))
    reid = data.get("study") == "reidentify"
    head = ["variation", "cost (eq. 6)", "cost / reference"]
    if reid:
        head += [f"{parameter('V_A').symbol_html} [m/s]", f"{parameter('V_B').symbol_html} "
                 "[m/s]", "cost of the reference conditions"]  # fmt: skip
    rows = []
    for row in data.get("rows") or []:
        cells = [escape(str(row.get("label", row.get("value")))), number(row.get("cost"), "cost"),
                 number(row.get("ratio"))]  # fmt: skip
        if reid:
            p = row.get("parameters") or {}
            cells += [number(p.get("V_A"), "m/s"), number(p.get("V_B"), "m/s"),
                      number(row.get("fixed_cost"), "cost")]  # fmt: skip
        rows.append(cells)
    what = ("identified again for each variation (the paper's Tables 6, 8)" if reid else
            "the reference conditions re-run for each variation (the paper's Tables 4, 5, 7)")
    param = str(data.get("param"))
    shown = escape(SENSITIVITY_PARAMETERS.get(param, param))
    return (f"<p>{shown[:1].upper() + shown[1:]} of vehicle {escape(str(data.get('vehicle')))}"
            f" ({unit}); {what}.</p>" + table(head, rows, cls="answer", ident=ident))


ANSWERS = {"posterior": posterior_answer, "identify": identify_answer, "replay": replay_answer,
           "sensitivity": sensitivity_answer}  # fmt: skip
TITLES = {"posterior": "The posterior: how fast, and how sure",
          "identify": "The identification: best point and evidence set",
          "replay": "The replayed case", "sensitivity": "Sensitivity to the mass properties"}
ORDER = ("posterior", "identify", "replay", "sensitivity")


def in_order(records: list[Record]) -> list[tuple[int, Record]]:
    return sorted(enumerate(records), key=lambda kr: ORDER.index(kr[1].kind))


def answer_section(records: list[Record], warnings: dict[int, list[PageWarning]]) -> str:
    parts = []
    for k, (index, record) in enumerate(in_order(records)):
        parts.append(f"<h3>{escape(TITLES[record.kind])} <small>(<code>"
                     f"{escape(str(record.path))}</code>)</small></h3>")  # fmt: skip
        ident = "answer" if k == 0 else f"answer-{k}"
        parts.append(rendered(record, "answer", ANSWERS[record.kind], ident=ident))
        parts.append(see_warnings(record, warnings.get(index, [])))
    return section("the-answer", "The answer", "".join(parts))


# ---- the case ---------------------------------------------------------------------------------

VEHICLE_ROWS = (("mass", "mass", "kg"), ("yaw_inertia", "yaw inertia", "kg m²"),
                ("cg_to_front_axle", "CG to front axle", "m"), ("wheelbase", "wheelbase", "m"),
                ("track", "track", "m"), ("length", "length", "m"), ("width", "width", "m"),
                ("front_overhang", "front overhang", "m"),
                ("rolling_resistance", "rolling resistance", "-"),
                ("max_slip_angle_deg", "slip angle of full lateral force", "deg"),
                ("blocked_wheels", "blocked wheels", ""), ("steer_deg", "steer (front)", "deg"),
                ("cg_offset", "CG offset from R (body frame)", "m"))  # fmt: skip


def _pose_row(label: str, x: object, y: object, yaw: object) -> tuple[str, ...]:
    return (label, number(x, "m"), number(y, "m"), number(yaw, "deg"))


def case_section(scenario: Scenario, records: list[Record]) -> str:
    doc = scenario.document
    html = [f"<p>{escape(str(doc.get('description', '')))}</p>"]
    if doc.get("source"):
        html.append(f"<p><b>Source:</b> {escape(str(doc['source']))}</p>")
    vehicles = {s: vehicle_record(scenario.vehicles[s], math.nan) for s in SIDES}
    rows = []
    for key, label, unit in VEHICLE_ROWS:
        cells = []
        for side in SIDES:
            value = vehicles[side][key]
            if isinstance(value, list):
                cells.append(", ".join(number(v, unit) if isinstance(v, float) else escape(str(v))
                                       for v in value) or "none")  # fmt: skip
            else:
                cells.append(number(value, unit))
        rows.append((escape(label), *cells, escape(unit)))
    for side in SIDES:
        post, pre = scenario.vehicles[side].post, scenario.vehicles[side].pre
        if post != pre:
            rows.append((f"after the impact ({side})", f"mass {number(post.mass, 'kg')} kg, "
                         f"inertia {number(post.yaw_inertia, 'kg m²')} kg m², CG offset "
                         f"{', '.join(number(v, 'm') for v in post.cg_offset)} m", "", ""))
    html.append("<h3>The vehicles</h3>" + table(("", "A", "B", "unit"), rows))
    computed = next((r.data.get("rest") for r in sorted(records, key=lambda r: ORDER.index(r.kind))
                     if isinstance(r.data.get("rest"), Mapping)), None)  # fmt: skip
    pose_rows = []
    for side in SIDES:
        at, rest = scenario.at_impact[side], scenario.measured_rest[side]
        pose_rows.append(_pose_row(f"{side} at impact", at.x, at.y, math.degrees(at.yaw)))
        pose_rows.append(_pose_row(f"{side} at rest, measured", rest.x, rest.y,
                                   math.degrees(rest.yaw)))  # fmt: skip
        if computed and isinstance(computed.get(side), Mapping):
            c = computed[side]
            pose_rows.append(_pose_row(f"{side} at rest, computed (best case)", c.get("x"),
                                       c.get("y"), c.get("yaw_deg")))  # fmt: skip
    html.append("<h3>Poses of the reference point R</h3>"
                + table(("", "x [m]", "y [m]", "yaw [deg]"), pose_rows)
                + f"<p>Impact point O = ({number(scenario.impact_point[0], 'm')}, "
                f"{number(scenario.impact_point[1], 'm')}) m. Admissible errors of the rest "
                f"poses: &#177;{number(scenario.admissible_position, 'm')} m in position, &#177;"
                f"{number(math.degrees(scenario.admissible_yaw), 'deg')} deg in yaw.</p>")
    if doc.get("notes"):
        html.append("<h3>Notes of the scenario (the reasoning behind inferred values)</h3>"
                    f'<p class="notes">{escape(str(doc["notes"]))}</p>')  # fmt: skip
    return section("the-case", f"The case: {scenario.name}", "".join(html))


# ---- the method, in sentences -----------------------------------------------------------------

ENGINES = {"batch": "the batch engine (many cases at once)",
           "pymunk": "the pymunk engine (the reference)"}  # fmt: skip


def sampler_kind(data: Mapping) -> tuple[str, str]:
    """Which sampler made a posterior ("nested", "emcee", "importance", else "other") and its
    raw name, from ``options.sampler`` and ``diagnostics.sampler``."""
    named = [mapping(data.get(k)).get("sampler") for k in ("options", "diagnostics")]
    texts = [t for t in named if isinstance(t, str) and t]
    for text in texts:
        low = text.lower()
        if low.startswith("nested") or "dynesty" in low:
            return "nested", text
        if "emcee" in low:
            return "emcee", text
        if "importance" in low:
            return "importance", text
    if texts:
        return "other", texts[0]  # a sampler this page does not know: named as recorded
    diag = mapping(data.get("diagnostics"))
    if "live_points_per_run" in diag:
        return "nested", "nested"
    if "walkers" in diag:
        return "emcee", "emcee"
    return "other", "an unnamed sampler"


def library_version(text: str, library: str) -> str:
    match = re.match(rf"\s*{library}\s+([0-9][\w.]*)", text)
    return f"{library} {match.group(1)}" if match else library


def convergence_sentence(diag: Mapping, chains: str) -> str:
    r_hat, ess = diag.get("r_hat_max"), diag.get("ess_min")
    r_text = (f"largest R-hat {number(r_hat)}" if is_number(r_hat)
              else "no R-hat (it needs two or more chains)")  # fmt: skip
    if diag.get("converged"):
        return (f"<b>It converged</b>: the {chains} agree ({r_text}, &#8804; {R_HAT_MAX} "
                f"needed) and the smallest effective sample size is {count(ess)} (&#8805; "
                f"{ESS_MIN} needed).")  # fmt: skip
    if diag.get("converged") is False:
        return (f"<b>It did not converge</b>: {r_text} (&#8804; {R_HAT_MAX} needed), smallest "
                f"effective sample size {count(ess)} (&#8805; {ESS_MIN} needed); the intervals "
                'are not reliable yet (see <a href="#warnings">Warnings</a>).')  # fmt: skip
    return "The record does not say whether it converged."


def sampler_sentences(data: Mapping) -> str:
    """Which sampler made the draws, its budget, and the convergence verdict."""
    diag, opts = mapping(data.get("diagnostics")), mapping(data.get("options"))
    kind, raw = sampler_kind(data)
    kept = diag.get("kept_draws")
    after = ""
    spent = (f"It simulated {plural(diag.get('evaluations'), 'case')} in "
             f"{seconds(data.get('wall_s'))}")  # fmt: skip
    if kind == "nested":
        library = library_version(str(diag.get("sampler", "")), "dynesty")
        runs = diag.get("runs")
        live = diag.get("live_points_per_run", opts.get("live_points"))
        walks = diag.get("walks", opts.get("walks"))
        first = (f"The posterior was made by <b>nested sampling</b> ({escape(library)}): "
                 f"{plural(runs, 'independent run')} of {count(live)} live points each, new "
                 f"points found by random walks of {count(walks)} steps, merged into one "
                 f"weighted sample and resampled to {plural(kept, 'equally weighted draw')}.")
        block, most, target = opts.get("runs"), opts.get("max_runs"), diag.get("target_ess")
        budget = spent + (f"; runs are added {count(block)} at a time until every parameter "
                          f"has an effective sample size of {count(target)}, at most "
                          f"{count(most)} runs." if is_number(block) and is_number(most)
                          else ".")  # fmt: skip
        chains = "runs"
    elif kind == "emcee":
        library = library_version(str(diag.get("sampler", "")), "emcee")
        walkers, steps, burn = diag.get("walkers"), diag.get("steps"), diag.get("burn_in")
        thin = diag.get("thin")
        kept_every = ("every step" if thin == 1 else f"every {ordinal(thin)} step"
                      if isinstance(thin, int) else "thinned steps")  # fmt: skip
        first = (f"The posterior was made by <b>ensemble MCMC</b> ({escape(library)}, "
                 f"differential-evolution moves) with {plural(walkers, 'walker')}: "
                 f"{plural(steps, 'step')}, the first {count(burn)} a warm-up, then "
                 f"{kept_every} of each walker kept: {plural(kept, 'draw')}.")
        sobol = opts.get("sobol_points")
        if is_number(sobol):
            first += (f" The walkers started from the best of {count(sobol)} Sobol' points of "
                      "the prior" + (" and the answers of an identification "
                                     f"(<code>{escape(str(opts['from_result']))}</code>)"
                                     if opts.get("from_result") else "") + ".")  # fmt: skip
        moved = diag.get("walkers_moved") or []
        if moved:
            first += (f" During the warm-up {plural(len(moved), 'stranded walker')} "
                      f"{'was' if len(moved) == 1 else 'were'} moved next to the others.")
        acceptance = diag.get("acceptance")
        budget = spent + (f" (a budget of {plural(opts['max_steps'], 'step')})"
                          if is_number(opts.get("max_steps")) else "") + (
            f"; {100 * acceptance:.0f} % of the proposed moves were accepted."
            if is_number(acceptance) else ".")  # fmt: skip
        chains = "walkers"
    elif kind == "importance":
        repeats, rounds = diag.get("repeats"), diag.get("rounds")
        first = ("The posterior was made by <b>adaptive importance sampling</b>"
                 + (f": {plural(repeats, 'independent repeat')}" if is_number(repeats) else "")
                 + (f" of {plural(rounds, 'round')} of proposals fitted to the draws so far"
                    if is_number(rounds) else "")
                 + (", merged" if is_number(repeats) and repeats > 1 else "")
                 + (f"; {plural(kept, 'equally weighted draw')}" if is_number(kept) else "")
                 + ".")  # fmt: skip
        budget = spent + "."
        chains = "repeats"
    else:
        first = (f"The posterior was made by <b>{escape(raw)}</b>"
                 + (f": {plural(kept, 'draw')}." if is_number(kept) else "."))
        budget = spent + "."
        chains = "chains"
    if diag.get("handover"):
        after += (" It did not converge on its own and was handed over to the nested sampler "
                  "(the record's diagnostics say how).")  # fmt: skip
    log_z, error = diag.get("log_evidence"), diag.get("log_evidence_error")
    if is_number(log_z):
        places = decimals_for(log_z)
        after += (f" The log evidence is {minus(fixed(log_z, places))}"
                  + (f" &#177; {fixed(error, places)}" if is_number(error) else "")
                  + " (natural log), to compare readings of the data by their Bayes "
                  "factor.")  # fmt: skip
    return f"<p>{first} {budget} {convergence_sentence(diag, chains)}{after}</p>"


def prior_words(entry: object, bounds: object, unit: str) -> tuple[str, str]:
    """A prior in words ("uniform from 5 to 35 m/s"), and its kind."""
    unit_text = unit_words(unit)
    low, high = (bounds[0], bounds[1]) if isinstance(bounds, list) and len(bounds) == 2 else (
        None, None)
    if entry == "uniform":
        entry = {"kind": "uniform", "low": low, "high": high}
    if isinstance(entry, Mapping) and "normal" in entry and isinstance(entry["normal"], list):
        mean, sd = (entry["normal"] + [None, None])[:2]
        entry = {"kind": "normal", "mean": mean, "sd": sd, "low": low, "high": high,
                 "truncated_to_bounds": True}  # fmt: skip
    entry = mapping(entry)
    kind = str(entry.get("kind", ""))
    if kind == "uniform":
        low_high = f"{typed(entry.get('low'))} to {typed(entry.get('high'))}"
        return f"uniform from {low_high}{unit_text}", kind
    if kind == "normal":
        words = f"normal, mean {typed(entry.get('mean'))}, sd {typed(entry.get('sd'))}"
        if entry.get("truncated_to_bounds", True) and entry.get("low") is not None:
            words += f", truncated to [{typed(entry.get('low'))}, {typed(entry.get('high'))}]"
        return words + unit_text, kind
    return escape(json.dumps(entry, default=str)), kind or "other"


def bounds_words(source: object) -> str:
    text = str(source or "scenario")
    if text == "scenario":
        return "scenario bounds"
    if text.startswith("scenario"):
        return "scenario bounds" + text[len("scenario"):]
    return "bounds from the " + text.replace("+/-", "&#177;")


def prior_table(data: Mapping) -> str:
    priors = mapping(data.get("priors"))
    if not priors:
        return ""
    bounds, sources = mapping(data.get("bounds")), mapping(data.get("bounds_source"))
    notes = mapping(mapping(data.get("scenario_document")).get("priors")).get("notes")
    rows = []
    for name in [n for n in PARAMETER_NAMES if n in priors] + [
            n for n in priors if n not in PARAMETER_NAMES]:  # fmt: skip
        q = parameter(name)
        entry = priors[name]
        words, kind = prior_words(entry, bounds.get(name), q.unit)
        given = mapping(entry)
        reason = given.get("source", given.get("reason"))
        if isinstance(reason, str) and reason:
            why = escape(reason)
        elif kind == "normal":
            why = "stated in the scenario" + (" (see its notes below)" if notes else "")
        else:
            why = escape(bounds_words(sources.get(name)))
        rows.append((escape(q.name), q.symbol_html, words, why))
    html = "<h4>The priors</h4>" + table(("unknown", "", "prior", "why"), rows, cls="priors")
    if isinstance(notes, str) and notes.strip():
        html += f'<p class="notes"><b>The scenario on its priors:</b> {escape(notes.strip())}</p>'
    return html


def error_model_sentence(uncertainty: object) -> str:
    u = mapping(uncertainty)
    if not u:
        return ""
    source = str(u.get("source", ""))
    said = ("as the scenario states" if source == "scenario" else
            "the default: half the admissible errors" if source.startswith("default") else
            escape(source))  # fmt: skip
    parts = [f"{UNCERTAINTY[k].text(u[k], unit=True).replace(' ', '&nbsp;')} {what}"
             for k, what in (("position_sd_m", "in each position coordinate"),
                             ("yaw_sd_deg", "in yaw")) if is_number(u.get(k))]  # fmt: skip
    others = [f"{escape(k.replace('_', ' '))} {typed(v)}" for k, v in u.items()
              if k not in ("position_sd_m", "yaw_sd_deg", "source")]  # fmt: skip
    return ("<p>The likelihood compares the simulated rest poses with the measured ones, with "
            f"independent normal errors of sd {' and '.join(parts + others)}"
            + (f" ({said})" if said else "") + ".</p>")  # fmt: skip


def settings_sentence(settings: object, *, pictures: bool = False) -> str:
    """The run-out settings (``sim.settings.RunoutSettings``) in one sentence."""
    s = mapping(settings)
    if not s:
        return ""

    def shown(key: str) -> str:
        q = SETTINGS[key]
        return typed(float(s[key]) * q.scale) + unit_words(q.unit)

    scheme = INTEGRATORS.get(str(s.get("integrator")), escape(str(s.get("integrator"))))
    words = []
    if "integrator" in s or "dt" in s:
        words.append("The run-out is integrated"
                     + (f" with {scheme}" if "integrator" in s else "")
                     + (f" in steps of {shown('dt')}" if is_number(s.get("dt")) else "")
                     + (f", for at most {shown('max_time')}"
                        if is_number(s.get("max_time")) else ""))  # fmt: skip
    if is_number(s.get("rest_speed")) and is_number(s.get("rest_yaw_rate")):
        words.append(f"a vehicle is at rest below {shown('rest_speed')} and "
                     f"{shown('rest_yaw_rate')}")
    if is_number(s.get("regularisation_speed")):
        words.append(f"Coulomb friction is smoothed below {shown('regularisation_speed')}")
    if pictures and is_number(s.get("trace_every")):
        words.append(f"the path is kept every {count(s['trace_every'])} steps for the pictures")
    known = {"integrator", "dt", "max_time", "rest_speed", "rest_yaw_rate",
             "regularisation_speed", "trace_every"}  # fmt: skip
    others = [f"{escape(k.replace('_', ' '))} {typed(v)}" for k, v in s.items()
              if k not in known]  # fmt: skip
    if others:
        words.append("other settings: " + ", ".join(others))
    return "<p>" + "; ".join(words) + ".</p>"


def seed_sentence(data: Mapping, options: Mapping) -> str:
    seed, workers = data.get("seed", options.get("seed")), options.get("workers")
    parts = []
    if isinstance(seed, int):
        parts.append(f"Seed {seed}")
    if isinstance(workers, int):
        parts.append(f"{plural(workers, 'worker')} (the numbers do not depend on how many)")
    return f"<p>{', '.join(parts)}.</p>" if parts else ""


def posterior_method(record: Record) -> str:
    data = record.data
    return ("<p>A Bayesian posterior of the unknowns given the measured rest poses: the "
            "priors below times the likelihood of the rest-pose errors.</p>"
            + error_model_sentence(data.get("uncertainty"))
            + sampler_sentences(data) + prior_table(data)
            + settings_sentence(data.get("settings"))
            + seed_sentence(data, mapping(data.get("options"))))  # fmt: skip


def bounds_sentence(data: Mapping) -> str:
    sources = mapping(data.get("bounds_source"))
    special = [(n, s) for n, s in sources.items() if s != "scenario"]
    if not sources:
        return ""
    if not special:
        return "The search bounds are the scenario's."
    listed = "; ".join(f"{name_html(n)}: {escape(bounds_words(s))}" for n, s in special)
    return f"The search bounds are the scenario's, except {listed}."


def identify_method(record: Record) -> str:
    data = record.data
    opts, stats = mapping(data.get("options")), mapping(data.get("stats"))
    engine = ENGINES.get(str(data.get("engine")), escape(str(data.get("engine"))))
    first = ("The paper's procedure (Section 3, Table 1): "
             f"{plural(opts.get('samples', stats.get('samples')), 'scrambled Sobol sample')} of "
             "the search bounds")  # fmt: skip
    if stats:
        first += (f" ({count(stats.get('samples_finished'))} finished, "
                  f"{count(stats.get('consistent'))} physically consistent), the Pareto set of "
                  f"their rest errors ({plural(stats.get('pareto_front'), 'case')})")
    first += (f", then Nelder-Mead from the best {plural(opts.get('starts'), 'start')}"
              + (f", at most {count(opts['max_evaluations'])} evaluations each"
                 if is_number(opts.get("max_evaluations")) else "")
              + "; the winner is re-simulated with the pymunk engine.")  # fmt: skip
    spent = ""
    if stats:
        cases = plural(stats.get("simulations"), "simulated case")
        spent = (f" The search ran on {engine}: {cases} "
                 f"({count(stats.get('refinement_evaluations'))} in the refinement) in "
                 f"{seconds(stats.get('wall_s'))}.")  # fmt: skip
    return (f"<p>{first}{spent} {bounds_sentence(data)}</p>"
            + settings_sentence(data.get("settings"), pictures=True)
            + seed_sentence(data, opts))  # fmt: skip


def replay_method(record: Record) -> str:
    data = record.data
    engine = ENGINES.get(str(data.get("engine")), escape(str(data.get("engine"))))
    return (f"<p>One simulation of the given pre-impact conditions with {engine}.</p>"
            + settings_sentence(data.get("settings"), pictures=True))


def sensitivity_method(record: Record) -> str:
    data = record.data
    param = str(data.get("param"))
    shown = escape(SENSITIVITY_PARAMETERS.get(param, param))
    phase = PHASES.get(str(data.get("phase")), escape(str(data.get("phase"))))
    engine = ENGINES.get(str(data.get("engine")), escape(str(data.get("engine"))))
    study = ("each variation identified again" if data.get("study") == "reidentify" else
             "the reference conditions re-run for each variation")  # fmt: skip
    text = (f"<p>The paper's Section 5 study of the mass properties on this case: {shown} of "
            f"vehicle {escape(str(data.get('vehicle')))} changed {phase}; {study}, with "
            f"{engine}.</p>")  # fmt: skip
    if data.get("notes"):
        text += f'<p class="notes">{escape(str(data["notes"]))}</p>'
    return text


METHODS = {"posterior": posterior_method, "identify": identify_method,
           "replay": replay_method, "sensitivity": sensitivity_method}  # fmt: skip


def method_section(records: list[Record]) -> str:
    parts = []
    for record in records:
        parts.append(f"<h3>{escape(TITLES[record.kind])} <small>(<code>"
                     f"{escape(str(record.path))}</code>)</small></h3>"
                     + rendered(record, "method", METHODS[record.kind]))  # fmt: skip
    return section("method", "Method and settings", "".join(parts))


# ---- figures ----------------------------------------------------------------------------------


def data_uri(png: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def figure(png: bytes, caption: str, *, cls: str = "wide", link: str | None = None) -> str:
    """A figure: the picture embedded (a data URI), optionally inside a link to its file."""
    img = f'<img alt="{escape(re.sub(r"<[^>]+>", "", caption))}" src="{data_uri(png)}">'
    if link:
        img = f'<a href="{escape(link)}">{img}</a>'
    return f'<figure class="{cls}">{img}<figcaption>{caption}</figcaption></figure>'


def read_draws(path: Path) -> dict[str, list[float]] | None:
    """The parameter columns of a draws.csv, or None when it cannot be read."""
    try:
        with path.open(encoding="utf-8", newline="") as handle:
            reader = csv.reader(handle)
            header = next(reader)
            wanted = {i: n for i, n in enumerate(header) if n in PARAMETER_NAMES}
            columns: dict[str, list[float]] = {n: [] for n in wanted.values()}
            for row in reader:
                for i, name in wanted.items():
                    columns[name].append(float(row[i]))
    except (OSError, StopIteration, ValueError, IndexError):
        return None
    return columns


def png_of(fig) -> bytes:
    from crashrecon.tools.render import plots

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=FIGURE_DPI)
    plots.close(fig)
    return buffer.getvalue()


def posterior_figures(record: Record) -> list[str]:
    """The speeds against each other, drawn here from draws.csv beside the record."""
    if record.draws is None:
        return ["<p>No <code>draws.csv</code> beside "
                f"<code>{escape(str(record.path))}</code>: no figure of the speeds.</p>"]
    columns = read_draws(record.draws)
    params = mapping(record.data.get("parameters"))
    free = tuple(n for n in PARAMETER_NAMES
                 if "median" in mapping(params.get(n)) and n in (columns or {}))  # fmt: skip
    if not columns or not {"V_A", "V_B"} <= set(free) or len(columns["V_A"]) < 2:
        return [f"<p>The draws in <code>{escape(str(record.draws))}</code> do not hold both "
                "free speeds: no figure of the speeds.</p>"]
    import numpy as np
    from crashrecon.tools.render.posterior_plots import speeds_figure

    name = str(record.data.get("scenario_name") or "posterior")
    measured = {k: v for k, v in measured_values(record.data).items() if k in ("V_A", "V_B")}
    out = []
    png = png_of(speeds_figure(np.asarray(columns["V_A"]), np.asarray(columns["V_B"]),
                               title=f"{name}: the speeds before the impact",
                               measured=measured))  # fmt: skip
    said = ("; the measured " + " and ".join(
        f"{parameter(k).symbol_html} {speed(v, 'm/s')}" for k, v in measured.items())
        + " (the scenario's reference, not used in the fit) drawn in orange") if measured else ""
    out.append(figure(png, "The speeds of the posterior draws, A against B: each dot a draw, "
                      "the shaded contours hold 50 % and 90 % of them; beside them each speed's "
                      f"histogram with its median and 90 % interval (dashed){said} (drawn from "
                      f"<code>{escape(str(record.draws))}</code>)."))  # fmt: skip
    return out


def link_to(path: Path, base: Path | None) -> str:
    """A relative link from the page's folder to ``path``."""
    if base is None:
        return path.name
    return Path(os.path.relpath(path.resolve(), base.resolve())).as_posix()


def figures_section(records: list[Record], base: Path | None) -> str:
    parts = []
    for record in records:
        if record.kind == "posterior":
            parts += rendered(record, "figures", posterior_figures)
        for path, caption in record.pictures:
            png = path.read_bytes()
            shown = f"<code>{escape(str(path))}</code>"
            if record.kind == "posterior" and path.name == "posterior.png":
                link = link_to(path, base)
                parts.append(figure(png, f"{escape(caption)}, every free parameter: a thumbnail; "
                                    f'click it, or open <a href="{escape(link)}">'
                                    f"{escape(path.name)}</a>, for the full size ({shown}).",
                                    cls="thumb", link=link))  # fmt: skip
            else:
                parts.append(figure(png, f"{escape(caption)} ({shown})."))
    if not parts:
        parts.append("<p>No pictures were found beside the records.</p>")
    return section("figures", "Figures", "".join(parts))


# ---- provenance -------------------------------------------------------------------------------


def provenance_section(records: list[Record], report_command: str, motion: Motion | None,
                       motion_record: Record | None) -> str:  # fmt: skip
    rows, commands = [], []
    for record in records:
        data = record.data
        versions = data["versions"] if isinstance(data.get("versions"), dict) else {}
        rows.append((f"<code>{escape(str(record.path))}</code>", escape(record.kind),
                     escape(str(data.get("version"))),
                     escape(", ".join(f"{k} {v}" for k, v in versions.items() if v)),
                     number(data.get("seed")),
                     f"<code>{escape(str(data.get('scenario_sha256') or ''))[:16]}</code>&#8230;"))
        commands.append(f"# {record.kind}: {record.path}\n{command_line(data)}")
    if motion is not None and motion_record is not None:
        commands.append("# the animation (re-simulated with pymunk from the record alone)\n"
                        + shlex.join(["crashrecon", "animate", str(motion_record.path)]))
    commands.append(f"# this report\n{report_command}")
    body = (table(("record", "kind", "crashrecon", "versions", "seed", "scenario SHA-256"), rows)
            + "<h3>The command lines that re-create every number</h3><p>Run from the folder "
            "they were run in (paths are as typed); the same scenario and seed give the same "
            "numbers with any number of workers.</p>"
            + f"<pre><code>{escape(chr(10).join(commands))}</code></pre>")  # fmt: skip
    return section("provenance", "Provenance", body)


# ---- the page ---------------------------------------------------------------------------------


def choose_motion(records: list[Record]) -> tuple[Record | None, str]:
    """The record whose case the page animates, or None and why none."""
    reasons = []
    for record in sorted(records, key=lambda r: MOTION_PREFERENCE.index(r.kind)):
        try:
            conditions(record.kind, record.data, str(record.path))
            scenario_of(record.data, str(record.path))
        except UsageError as exc:
            reasons.append(str(exc))
            continue
        return record, ""
    return None, "; ".join(reasons) or "no record holds a case"


def page_folder(records: list[Record], report_command: str, out: Path | None) -> Path | None:
    """The folder the page is written to: ``out``'s, else the ``--out`` of the command line
    that makes it, else the first record's folder (where ``crashrecon report`` writes it
    unless told otherwise)."""
    if out is not None:
        return out.parent
    try:
        words = shlex.split(report_command)
    except ValueError:
        words = []
    for k, word in enumerate(words):
        if word == "--out" and k + 1 < len(words):
            return Path(words[k + 1]).parent
        if word.startswith("--out="):
            return Path(word[len("--out="):]).parent
    return records[0].path.parent if records else None


def report_html(records: list[Record], *, report_command: str, out: Path | None = None) -> str:
    """The whole page; ``out`` the file it is written to (links to files beside the records
    are relative to its folder: ``page_folder``)."""
    motion_record, why_not = choose_motion(records)
    motion = None
    scenario: Scenario | None
    if motion_record is not None:
        parameters, label = conditions(motion_record.kind, motion_record.data,
                                       str(motion_record.path))  # fmt: skip
        scenario = scenario_of(motion_record.data, str(motion_record.path))
        motion = simulate_motion(scenario, parameters, fps=PLAYER_FPS, speed=1.0, label=label)
    else:
        source = next((r for r in records if isinstance(r.data.get("scenario_document"), dict)),
                      None)  # fmt: skip
        scenario = scenario_of(source.data, str(source.path)) if source else None
    named = [str(r.data["scenario_name"]) for r in records if r.data.get("scenario_name")]
    name = scenario.name if scenario else (named[0] if named else "crashrecon")
    kinds = ", ".join(sorted({r.kind for r in records}, key=ORDER.index))
    warnings, by_record = gather_warnings(records)
    sections = [answer_section(records, by_record), warnings_section(warnings, records)]
    before = before_the_impact(records, figure=figure, png_of=png_of)
    if before:
        sections.insert(1, section("before-the-impact", "Before the impact", before))
    if motion is not None:
        sections.append(section("animation", "The crash, animated", player_html(motion)))
    else:
        sections.append(section("animation", "The crash, animated",
                                box("warning", [f"No animation: {escape(why_not)}"])))
    if scenario is not None:
        sections.append(case_section(scenario, records))
    base = page_folder(records, report_command, out)
    sections += [method_section(records), figures_section(records, base),
                 provenance_section(records, report_command, motion, motion_record)]
    titles = re.findall(r'<section id="([^"]+)"><h2>([^<]+)</h2>', "".join(sections))
    nav = "".join(f'<li><a href="#{i}">{t}</a></li>' for i, t in titles)
    script = f"<script>{PLAYER_SCRIPT}</script>" if motion is not None else ""
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<meta name="generator" content="crashrecon">
<link rel="icon" href="data:,">
<title>{escape(name)}: reconstruction report</title>
<style>{STYLE}</style>
</head>
<body>
<header><h1>{escape(name)}: reconstruction report</h1>
<p class="lead">Made by crashrecon from {plural(len(records), 'record')}: {escape(kinds)}. The
answer comes first; how it was found, and how to re-create every number, follow.</p>
<nav><ol>{nav}</ol></nav></header>
{"".join(sections)}
<footer>crashrecon: an open implementation of M. Gobbi, G. Mastinu, G. Previati, <i>The effect
of mass properties on road accident reconstruction</i>. This page is self-contained: it
fetches nothing.</footer>
{script}
</body>
</html>
"""
