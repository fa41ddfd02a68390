"""One self-contained HTML page per reconstruction: the answer first, then how it was found.

Everything is inside the file: the style sheet, the pictures (PNG data URIs), the
animation (inline SVG and a small script); nothing is fetched, so the page opens
with no network and prints (one section per page).
"""

from __future__ import annotations

import base64
import json
import math
import re
import shlex
from collections.abc import Callable, Iterable, Mapping
from html import escape
from importlib import resources

from crashrecon.sim.conditions import PARAMETER_NAMES, PARAMETER_UNITS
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

STYLE = resources.files("crashrecon.tools.render").joinpath("report.css").read_text("utf-8")
PLAYER_FPS = 25.0  # [1/s] frames of crash time per second in the page's player
KMH = 3.6  # [km/h per m/s]
ADMISSIBLE_COST = 1.0  # [-] eq. (6): both vehicles within the admissible errors
R_HAT_MAX = 1.01  # [-] POSTERIOR.md: converged when R-hat <= 1.01 ...
ESS_MIN = 400  # [-] ... and ESS >= 400 per parameter
DESCRIPTION = {
    "a_deg": "impact-surface angle", "e": "restitution", "lambda": "impulse ratio",
    "K_A": "crush modulus of A", "K_B": "crush modulus of B", "f_A": "tyre-road friction, A",
    "f_B": "tyre-road friction, B", "V_A": "speed of A before impact",
    "V_B": "speed of B before impact", "dir_A_deg": "direction of A's velocity",
    "dir_B_deg": "direction of B's velocity", "omega_A": "yaw rate of A before impact",
    "omega_B": "yaw rate of B before impact",
}  # fmt: skip
DECIMALS = {"m/s": 2, "m": 2, "deg": 1, "rad/s": 3, "-": 3}


# ---- formatting -------------------------------------------------------------------------------


def number(value: object, unit: str = "-") -> str:
    """A number as a person reads it: fixed decimals by unit, else 4 significant digits."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return escape(str(value)) if value is not None else "&#8212;"
    if isinstance(value, int):  # counts, seeds, sizes: every digit
        return str(value).replace("-", "&#8722;")
    if not math.isfinite(value):
        return "&#8212;"
    if unit in DECIMALS:
        return f"{value:.{DECIMALS[unit]}f}".replace("-", "&#8722;")
    return f"{value:.4g}".replace("-", "&#8722;")


def with_kmh(value: object, unit: str) -> str:
    text = number(value, unit)
    if unit == "m/s" and isinstance(value, int | float) and math.isfinite(value):
        text += f" <small>({value * KMH:.1f} km/h)</small>"
    return text


def unit_of(name: str) -> str:
    return PARAMETER_UNITS.get(name, "-")


def table(head: Iterable[str], rows: Iterable[Iterable[str]], *, cls: str = "",
          ident: str = "") -> str:  # fmt: skip
    """An HTML table; cells are HTML already (escape text before)."""
    attrs = (f' class="{cls}"' if cls else "") + (f' id="{ident}"' if ident else "")
    head_html = "".join(f"<th>{h}</th>" for h in head)
    body = "".join("<tr>" + "".join(_cell(c) for c in row) + "</tr>" for row in rows)
    return f"<table{attrs}><thead><tr>{head_html}</tr></thead><tbody>{body}</tbody></table>"


def _cell(html: str) -> str:
    numeric = bool(re.match(r"^(&#8722;|-)?[0-9.]", html)) or html.startswith("&#8212;")
    return f'<td class="num">{html}</td>' if numeric else f"<td>{html}</td>"


def flat_rows(data: Mapping, prefix: str = "") -> list[tuple[str, str]]:
    """Nested settings as (dotted key, value) rows, for records whose shape may grow."""
    rows: list[tuple[str, str]] = []
    for key, value in data.items():
        name = f"{prefix}{key}"
        same = {json.dumps(v) for v in value.values()} if isinstance(value, Mapping) else set()
        if isinstance(value, Mapping) and len(value) > 3 and len(same) == 1:
            rows.append((f"{name} (every one)", number(next(iter(value.values())), "")))
        elif isinstance(value, Mapping) and value:
            rows += flat_rows(value, f"{name}.")
        elif isinstance(value, list) and all(isinstance(v, int | float) for v in value):
            rows.append((name, ", ".join(number(v) for v in value) or "[]"))
        elif isinstance(value, list | dict):
            rows.append((name, escape(json.dumps(value, default=str))))
        else:
            rows.append((name, number(value, "")))
    return rows


def key_values(data: Mapping) -> str:
    return table(("setting", "value"), ((f"<code>{escape(k)}</code>", v)
                                        for k, v in flat_rows(data)))  # fmt: skip


def box(kind: str, paragraphs: Iterable[str]) -> str:
    return f'<div class="box {kind}">' + "".join(f"<p>{p}</p>" for p in paragraphs if p) + (
        "</div>")


def section(ident: str, title: str, body: str) -> str:
    return f'<section id="{ident}"><h2>{escape(title)}</h2>{body}</section>'


def command_line(data: Mapping) -> str:
    line = data.get("command_line")
    if isinstance(line, list) and all(isinstance(a, str) for a in line):
        return shlex.join(line)
    return "(not recorded)"


# ---- the answer -------------------------------------------------------------------------------

EXCEEDANCE = re.compile(r"^\s*(\w+)\s*(>=|<=|>|<)\s*([-+0-9.eE]+)\s*$")


def exceedance_text(key: str, probability: object) -> str:
    match = EXCEEDANCE.match(key)
    if match:
        name, op, raw = match.groups()
        unit = unit_of(name)
        threshold = float(raw)
        shown = f"{escape(name)} {escape(op)} {number(threshold, unit)} {escape(unit)}"
        if unit == "m/s":
            shown += f" <small>({threshold * KMH:.1f} km/h)</small>"
    else:
        shown = escape(key)
    if isinstance(probability, int | float) and not isinstance(probability, bool):
        return f"P({shown}) = <b>{probability:.2f}</b>"
    return f"P({shown}) = {number(probability)}"


def interval(entry: Mapping, key: str = "interval_90") -> tuple[object, object]:
    """(low, high) of an interval entry, or two blanks when it is not a pair."""
    pair = entry.get(key)
    return (pair[0], pair[1]) if isinstance(pair, list) and len(pair) == 2 else (None, None)


def rendered(record: Record, what: str, build: Callable[..., str], **options) -> str:
    """``build(record, **options)``, a record of an unexpected shape a ``UsageError``."""
    try:
        return build(record, **options)
    except (AttributeError, KeyError, TypeError, ValueError, IndexError) as exc:
        raise UsageError(f"{record.path}: this {record.kind} record has an unexpected shape "
                         f"for its {what} ({type(exc).__name__}: {exc})") from None


def posterior_answer(record: Record, *, ident: str) -> str:
    data = record.data
    params = data.get("parameters") or {}
    rows, fixed = [], []
    for name, entry in params.items():
        if not isinstance(entry, Mapping):
            continue
        unit = unit_of(name)
        if "median" not in entry:
            fixed.append(f"{escape(name)} = {number(entry.get('value'), unit)} {unit}")
            continue
        low, high = interval(entry)
        rows.append((f"<code>{escape(name)}</code>", escape(DESCRIPTION.get(name, "")),
                     with_kmh(entry.get("median"), unit),
                     f"{number(low, unit)} &#8211; {number(high, unit)}", escape(unit),
                     number(entry.get("ess"), "count"), number(entry.get("r_hat"))))  # fmt: skip
    html = [table(("unknown", "", "median", "90 % interval", "unit", "ESS", "R-hat"), rows,
                  cls="answer", ident=ident)]  # fmt: skip
    if fixed:
        html.append(f"<p>Fixed, not inferred: {'; '.join(fixed)}.</p>")
    exceedance = data.get("exceedance") or {}
    if exceedance:
        items = "".join(f"<li>{exceedance_text(k, v)}</li>" for k, v in exceedance.items())
        html.append(f"<h3>Probabilities asked for</h3><ul>{items}</ul>")
    impact = data.get("impact")
    if isinstance(impact, Mapping) and impact:
        impact_rows, notes = [], []
        for name, entry in impact.items():
            if isinstance(entry, str):  # a convention, e.g. of the PDOF: a note, not a row
                notes.append(f"<p class=\"note\">{escape(entry)}</p>")
            elif isinstance(entry, Mapping):
                low, high = interval(entry)
                impact_rows.append((escape(name), number(entry.get("median"), ""),
                                    f"{number(low, '')} &#8211; {number(high, '')}"))  # fmt: skip
            else:
                impact_rows.append((escape(name), number(entry, ""), ""))
        html.append("<h3>The impact</h3>" + table(("quantity", "median", "90 % interval"),
                                                  impact_rows) + "".join(notes))  # fmt: skip
    html.append(posterior_verdict(data))
    return "".join(html)


def posterior_verdict(data: Mapping) -> str:
    """The fit and the convergence in plain words; a warning box when either fails."""
    fit = data.get("fit") or {}
    diag = data.get("diagnostics") or {}
    fraction = fit.get("fraction_admissible")
    best, median = fit.get("best_cost"), fit.get("median_cost")
    note = str(fit.get("message") or "")
    message = "" if note.lower() in ("", "ok") else f"The sampler says: {escape(note)}"
    out = []
    noise = fit.get("error_model_check") or {}
    if fit.get("misfit") and noise.get("consistent"):
        out.append(box("warning", [
            "<b>No posterior draw is within the admissible errors</b> (best cost "
            f"{number(best)}, where &#8804; {ADMISSIBLE_COST:g} is the paper's allowance), but "
            "the best draw misses the measured rest poses by about what the stated measurement "
            f"uncertainty allows (chi-square {number(noise.get('chi2_best'))} on 6, p = "
            f"{number(noise.get('p_value'))}): read the intervals with that allowance in mind.",
            message]))  # fmt: skip
    elif fit.get("misfit") or (isinstance(fraction, int | float) and fraction <= 0):
        out.append(box("bad", [
            "<b>The model does not reproduce the evidence.</b> No posterior draw puts both "
            f"vehicles within the admissible errors (best cost {number(best)}, where "
            f"&#8804; {ADMISSIBLE_COST:g} is needed). The data, the reading of the data or the "
            "model is wrong; the intervals above describe the best the model can do, not the "
            "crash.", message]))  # fmt: skip
    elif isinstance(fraction, int | float):
        out.append(box("good", [
            f"<b>The fit is good:</b> {fraction:.0%} of the posterior draws put both vehicles "
            f"within the admissible errors (best cost {number(best)}, median cost "
            f"{number(median)}; a cost &#8804; {ADMISSIBLE_COST:g} means within them).",
            message]))  # fmt: skip
    if diag.get("converged") is False:
        out.append(box("warning", [
            "<b>The sampler did not converge</b>: the intervals are not reliable yet. "
            f"Largest R-hat {number(diag.get('r_hat_max'))} (needs &#8804; {R_HAT_MAX}), "
            f"smallest ESS {number(diag.get('ess_min'), 'count')} (needs &#8805; {ESS_MIN}); "
            "run longer (more steps, or more runs with the nested sampler)."]))  # fmt: skip
    warnings = data.get("warnings") or []
    if warnings:
        items = [f"<b>{escape(str(w.get('code', 'warning')))}</b>: "
                 f"{escape(str(w.get('message', '')))}" + (
                     f" ({number(w['value'])})" if w.get("value") is not None else "")
                 for w in warnings if isinstance(w, Mapping)]  # fmt: skip
        out.append(box("warning", items))
    return "".join(out)


def identify_answer(record: Record, *, ident: str) -> str:
    data = record.data
    if data.get("parameters") is None:
        return box("bad", [f"<b>No reconstruction:</b> {escape(str(data.get('message', '')))}"])
    params, bounds = data["parameters"], data.get("bounds") or {}
    evidence = data.get("evidence_set") or {}
    ranges = evidence.get("ranges") or {}
    rows = []
    for name in PARAMETER_NAMES:
        unit = unit_of(name)
        lo, hi = (bounds.get(name) or [None, None])[:2]
        is_fixed = lo is not None and lo == hi
        span = ranges.get(name)
        shown = "fixed" if is_fixed else ("none" if not span else
                f"{number(span['min'], unit)} &#8211; {number(span['max'], unit)}")  # fmt: skip
        rows.append((f"<code>{escape(name)}</code>", escape(DESCRIPTION.get(name, "")),
                     with_kmh(params.get(name), unit), shown,
                     f"{number(lo, unit)} (fixed)" if is_fixed else
                     f"{number(lo, unit)} &#8211; {number(hi, unit)}", escape(unit)))  # fmt: skip
    count = evidence.get("count", 0)
    cost = data.get("cost")
    html = [table(("unknown", "", "best point", "evidence set", "search bounds", "unit"), rows,
                  cls="answer", ident=ident),
            f"<p>The <b>evidence set</b> is the range of each parameter over the {count} "
            f"evaluated cases with cost &#8804; {ADMISSIBLE_COST:g} (both rest positions within "
            "the admissible errors): every value inside it fits the evidence about as well as "
            "the best point does.</p>"]  # fmt: skip
    if data.get("partial"):
        html.append(box("warning", ["<b>Partial result:</b> the run was stopped "
                                    f"({escape(str(data.get('interrupted_by') or 'early'))}) "
                                    "before it finished."]))  # fmt: skip
    if isinstance(cost, int | float) and cost <= ADMISSIBLE_COST:
        html.append(box("good", [f"<b>The fit is good:</b> the best case puts both vehicles "
                                 f"within the admissible errors (cost {number(cost)} &#8804; "
                                 f"{ADMISSIBLE_COST:g})."]))  # fmt: skip
    else:
        html.append(box("bad", [f"<b>Nothing is admissible:</b> the best case misses the measured"
                                f" rest positions (cost {number(cost)} &gt; "
                                f"{ADMISSIBLE_COST:g}). The data, the reading of the data or "
                                "the model is wrong."]))  # fmt: skip
    return "".join(html)


def replay_answer(record: Record, *, ident: str) -> str:
    data = record.data
    params = data.get("parameters") or {}
    rows = [(f"<code>{escape(n)}</code>", escape(DESCRIPTION.get(n, "")),
             with_kmh(params.get(n), unit_of(n)), escape(unit_of(n)))
            for n in PARAMETER_NAMES]  # fmt: skip
    cost = data.get("cost")
    verdict = ("within" if isinstance(cost, int | float) and cost <= ADMISSIBLE_COST
               else "outside")  # fmt: skip
    return (table(("parameter", "", "value", "unit"), rows, cls="answer", ident=ident)
            + f"<p>These given conditions put the vehicles {verdict} the admissible errors "
            f"(cost {number(cost)}).</p>")  # fmt: skip


def sensitivity_answer(record: Record, *, ident: str) -> str:
    data = record.data
    unit = escape(str(data.get("unit", "")))
    reid = data.get("study") == "reidentify"
    head = ["variation", "cost (eq. 6)", "cost / reference"]
    if reid:
        head += ["V_A [m/s]", "V_B [m/s]", "cost of the reference conditions"]
    rows = []
    for row in data.get("rows") or []:
        cells = [escape(str(row.get("label", row.get("value")))), number(row.get("cost")),
                 number(row.get("ratio"))]  # fmt: skip
        if reid:
            p = row.get("parameters") or {}
            cells += [number(p.get("V_A"), "m/s"), number(p.get("V_B"), "m/s"),
                      number(row.get("fixed_cost"))]  # fmt: skip
        rows.append(cells)
    what = ("identified again for each variation (the paper's Tables 6, 8)" if reid else
            "the reference conditions re-run for each variation (the paper's Tables 4, 5, 7)")
    return (f"<p>{escape(str(data.get('param')))} of vehicle {escape(str(data.get('vehicle')))}"
            f" ({unit}); {what}.</p>" + table(head, rows, cls="answer", ident=ident))


ANSWERS = {"posterior": posterior_answer, "identify": identify_answer, "replay": replay_answer,
           "sensitivity": sensitivity_answer}  # fmt: skip
TITLES = {"posterior": "The posterior: how fast, and how sure",
          "identify": "The identification: best point and evidence set",
          "replay": "The replayed case", "sensitivity": "Sensitivity to the mass properties"}
ORDER = ("posterior", "identify", "replay", "sensitivity")


def answer_section(records: list[Record]) -> str:
    parts = []
    for k, record in enumerate(sorted(records, key=lambda r: ORDER.index(r.kind))):
        parts.append(f"<h3>{escape(TITLES[record.kind])} <small>(<code>"
                     f"{escape(str(record.path))}</code>)</small></h3>")  # fmt: skip
        ident = "answer" if k == 0 else f"answer-{k}"
        parts.append(rendered(record, "answer", ANSWERS[record.kind], ident=ident))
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
    shas = {str(r.data["scenario_sha256"]) for r in records if r.data.get("scenario_sha256")}
    if len(shas) > 1:
        html.append(box("warning", ["<b>The records come from different scenario files</b> "
                                    f"(SHA-256 {', '.join(sorted(s[:12] for s in shas))}); "
                                    "the case below is the first record's."]))  # fmt: skip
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
            rows.append((f"after the impact ({side})", f"mass {number(post.mass)} kg, inertia "
                         f"{number(post.yaw_inertia)} kg m², CG offset "
                         f"{', '.join(number(v) for v in post.cg_offset)} m", "", ""))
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


# ---- method, figures, provenance --------------------------------------------------------------


def method_section(records: list[Record]) -> str:
    parts = []
    for record in records:
        data = record.data
        if record.kind == "identify":
            shown = {"engine of the search": data.get("engine"),
                     "options": data.get("options"), "bounds from": data.get("bounds_source"),
                     "statistics": data.get("stats"), "run-out settings": data.get("settings")}
            intro = ("The paper's procedure (Section 3, Table 1): scrambled Sobol' sampling of "
                     "the bounds, the physical-consistency filter, the Pareto set of the rest "
                     "errors, Nelder-Mead from the best starts; the winner re-simulated with "
                     "pymunk.")
        elif record.kind == "posterior":
            shown = {"error model (sd of the rest poses)": data.get("uncertainty"),
                     "priors": data.get("priors"), "sampler": data.get("diagnostics"),
                     "wall time [s]": data.get("wall_s")}
            intro = ("A Bayesian posterior (POSTERIOR.md): the priors below, a Gaussian "
                     "likelihood of the rest-pose errors, sampled by an ensemble sampler.")
        elif record.kind == "replay":
            shown = {"engine": data.get("engine"), "run-out settings": data.get("settings")}
            intro = "One simulation of given pre-impact conditions."
        else:
            shown = {k: data.get(k) for k in ("study", "param", "vehicle", "phase", "engine",
                                              "options", "notes") if data.get(k) is not None}
            intro = "The paper's Section 5 study of the mass properties on this case."
        shown = {k: v for k, v in shown.items() if v is not None}
        parts.append(f"<h3>{escape(record.kind)} <small>(<code>{escape(str(record.path))}"
                     f"</code>)</small></h3><p>{escape(intro)}</p>{key_values(shown)}")
    return section("method", "Method and settings", "".join(parts))


def figures_section(records: list[Record]) -> str:
    parts = []
    for record in records:
        for path, caption in record.pictures:
            encoded = base64.b64encode(path.read_bytes()).decode("ascii")
            parts.append(f'<figure><img alt="{escape(caption)}" '
                         f'src="data:image/png;base64,{encoded}"><figcaption>{escape(caption)} '
                         f"(<code>{escape(str(path))}</code>).</figcaption></figure>")
    if not parts:
        parts.append("<p>No pictures were found beside the records.</p>")
    return section("figures", "Figures", "".join(parts))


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


def report_html(records: list[Record], *, report_command: str) -> str:
    """The whole page."""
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
    sections = [answer_section(records)]
    if motion is not None:
        sections.append(section("animation", "The crash, animated", player_html(motion)))
    else:
        sections.append(section("animation", "The crash, animated",
                                box("warning", [f"No animation: {escape(why_not)}"])))
    if scenario is not None:
        sections.append(case_section(scenario, records))
    sections += [method_section(records), figures_section(records),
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
<p class="lead">Made by crashrecon from {len(records)} record(s): {escape(kinds)}. The answer
comes first; how it was found, and how to re-create every number, follow.</p>
<nav><ol>{nav}</ol></nav></header>
{"".join(sections)}
<footer>crashrecon: an open implementation of M. Gobbi, G. Mastinu, G. Previati, <i>The effect
of mass properties on road accident reconstruction</i>. This page is self-contained: it
fetches nothing.</footer>
{script}
</body>
</html>
"""
