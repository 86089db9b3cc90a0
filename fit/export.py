"""Fitted parameters as tables (CSV, JSON, Markdown, LaTeX) and as renderer inputs (Mitsuba, Klems).

Every table (CSV, JSON, Markdown, LaTeX, HTML) has one row per PARAMS.json: the fabric (the stem of the file the fit read,
or of the PARAMS file when that is unknown), the model, the side (T/R), one column
per parameter that any row has, and the fit's log₁₀ RMS and point count. Values carry
their standard errors: ``value ± stderr`` in Markdown and LaTeX (the error rounded to
two significant digits, the value to the same decimal place), separate ``NAME`` and
``NAME_stderr`` columns in CSV and JSON. A fixed parameter is marked ``(fixed)``; one
the data do not determine is left empty (``—``), never given an arbitrary value.

Renderer inputs
---------------
``mitsuba``
    A Mitsuba 3 XML fragment with, per fabric, ``<bsdf type="weave_bsstdf" id="FABRIC">``
    naming its PARAMS.json files (``<string name="transmission">`` and/or
    ``"reflection"``, absolute paths: the fabric's first fit of each side), which the
    project's plugin (:mod:`weave_sim.render.bsdf`, registered by importing :mod:`weave_sim.render`) loads as
    they are (the sample frame of docs/formats.md: normal +z, weft along the mesh's u; the unscattered part
    is a ``ballistic`` table that ``weave-sim render`` adds from the sweep's tile). And per
    fabric a clearly named approximation, ``<bsdf type="mask" id="FABRIC_stock_approximation">``,
    for stock Mitsuba 3 without the plugin: a two-sided ``diffuse`` behind a ``mask`` whose
    see-through fraction is the models' hemispherical transmittance at normal incidence
    and whose diffuse part reflects their hemispherical reflectance (0 for a side not
    fitted). It keeps the energy but passes transmitted light unscattered.
``klems``
    An LBNL BSDF XML file in the layout WINDOW writes (:func:`export_klems`,
    :func:`fit.klems.write_klems`): the Klems full basis, patch-averaged, visible and
    solar bands, Transmission Front/Back (the ballistic part on the diagonal) and, given
    a reflection fit, Reflection Front/Back; the ``Material`` block with name,
    manufacturer, thickness and openness. pywincalc (WINDOW's engine), Radiance and,
    through WINDOW's IDF export, EnergyPlus read it.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fit.klems import write_klems
from fit.params_file import fitted_from_doc, read_params_doc
from weave.errors import InputError

TABLE_FORMATS = ("csv", "json", "md", "latex", "html")
FORMATS = (*TABLE_FORMATS, "mitsuba", "klems")
METRIC_COLUMNS = ("log10_rms", "points")
_LATEX_NAMES = {"rho": r"\rho", "tau": r"\tau", "tau0": r"\tau_0", "eta": r"\eta"}


@dataclass
class Record:
    """One PARAMS.json: its document and the model it describes.

    Attributes
    ----------
    path : str
    doc : dict
        The parsed document.
    fitted : fit.result.FittedModel
    """

    path: str
    doc: dict
    fitted: object

    @property
    def fabric(self) -> str:
        source = (self.doc.get("source") or {}).get("file") if isinstance(self.doc.get("source"), dict) else None
        return Path(source).stem if source else Path(self.path).stem.removesuffix(".params")

    @property
    def side(self) -> str:
        return str(self.doc.get("side", self.fitted.model.side))

    @property
    def model(self) -> str:
        return str(self.doc["model"])


def load_records(paths) -> list[Record]:
    """Read PARAMS.json files (InputError naming the file for anything unreadable)."""
    records = []
    for path in paths:
        doc = read_params_doc(path)
        records.append(Record(str(path), doc, fitted_from_doc(doc, path)))  # validates and builds the model
    if not records:
        raise InputError("no PARAMS.json given", section="PARAMS")
    return records


# ---------------------------------------------------------------------------------------
# Tables
# ---------------------------------------------------------------------------------------
def parameter_columns(records) -> list[str]:
    """Parameter names in order of first appearance over the rows."""
    names = []
    for record in records:
        for name in record.doc["parameters"]:
            if name not in names:
                names.append(name)
    return names


def rows(records) -> list[dict]:
    """One flat dict per record: fabric, model, side, NAME / NAME_stderr / NAME_status, metrics."""
    columns = parameter_columns(records)
    out = []
    for record in records:
        row = {"fabric": record.fabric, "model": record.model, "side": record.side}
        for name in columns:
            entry = record.doc["parameters"].get(name) or {}
            row[name] = entry.get("value")
            row[f"{name}_stderr"] = entry.get("stderr")
            row[f"{name}_status"] = ("fixed" if entry.get("fixed") else "derived" if entry.get("derived")
                                     else "undetermined" if entry.get("value") is None
                                     else "combination" if entry.get("determined") is False else "fitted")
        metrics = record.doc.get("metrics") or {}
        for name in METRIC_COLUMNS:
            row[name] = metrics.get(name)
        out.append(row)
    return out


def format_uncertain(value, stderr, pm: str = " ± ") -> str:
    """``value ± stderr`` with the error to two significant digits and the value to match.

    >>> format_uncertain(0.0093597, 0.000213)
    '0.00936 ± 0.00021'
    >>> format_uncertain(0.962, None)
    '0.962'
    """
    if value is None:
        return ""
    if stderr is None or not math.isfinite(stderr) or stderr <= 0:
        return f"{value:.4g}"
    decimals = max(0, 1 - int(math.floor(math.log10(stderr))))
    if decimals > 12 or abs(value) >= 1e6:
        return f"{value:.3g}{pm}{stderr:.2g}"
    return f"{value:.{decimals}f}{pm}{stderr:.{decimals}f}"


def _cell(row, name, pm=" ± ", missing="—", fixed=" (fixed)", combination="*") -> str:
    """A table cell; ``combination`` marks a value only determined together with others."""
    status = row[f"{name}_status"]
    if status == "undetermined":
        return missing
    if status == "combination":
        return format_uncertain(row[name], None, pm) + combination
    text = format_uncertain(row[name], None if status == "fixed" else row[f"{name}_stderr"], pm)
    return text + fixed if status == "fixed" else text


def _metric(value) -> str:
    return "" if value is None else f"{value:.4f}" if isinstance(value, float) else str(value)


def table_csv(records) -> str:
    buffer = io.StringIO()
    columns = parameter_columns(records)
    header = ["fabric", "model", "side"] + [c for n in columns for c in (n, f"{n}_stderr")] + list(METRIC_COLUMNS)
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    for row in rows(records):
        writer.writerow(["" if row[c] is None else row[c] for c in header])
    return buffer.getvalue()


def table_json(records) -> str:
    columns = parameter_columns(records)
    doc = []
    for row, record in zip(rows(records), records):
        doc.append({"fabric": row["fabric"], "model": row["model"], "side": row["side"], "params_file": record.path,
                    "parameters": {n: {"value": row[n], "stderr": row[f"{n}_stderr"], "status": row[f"{n}_status"]}
                                   for n in columns if n in record.doc["parameters"]},
                    "metrics": {m: row[m] for m in METRIC_COLUMNS}})
    return json.dumps(doc, indent=2, ensure_ascii=False) + "\n"


def table_markdown(records) -> str:
    columns = parameter_columns(records)
    header = ["fabric", "model", "side", *columns, "log₁₀ RMS", "points"]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(" --- " for _ in header) + "|"]
    for row in rows(records):
        cells = [row["fabric"], row["model"], row["side"], *(_cell(row, n) for n in columns),
                 _metric(row["log10_rms"]), _metric(row["points"])]
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    if any(line.count("*|") or line.count("* |") for line in lines[2:]):
        lines += ["", "\\*: determined only together with another parameter (see the fit's identifiability); "
                      "—: not determined by the data."]
    return "\n".join(lines) + "\n"


def table_html(records) -> str:
    """An HTML ``<table class="params">`` (a fragment: no page around it), notes as in Markdown."""
    from html import escape

    columns = parameter_columns(records)
    header = ["fabric", "model", "side", *columns, "log₁₀ RMS", "points"]
    lines = ['<table class="params">', "<thead><tr>" + "".join(f"<th>{escape(h)}</th>" for h in header)
             + "</tr></thead>", "<tbody>"]
    cells_all = []
    for row in rows(records):
        cells = [row["fabric"], row["model"], row["side"], *(_cell(row, n) for n in columns),
                 _metric(row["log10_rms"]), _metric(row["points"])]
        cells_all += cells
        lines.append("<tr>" + "".join(f"<td>{escape(str(c))}</td>" for c in cells) + "</tr>")
    lines.append("</tbody></table>")
    if any(str(c).endswith("*") for c in cells_all):
        lines.append('<p class="note">*: determined only together with another parameter (see the fit\'s '
                     "identifiability); —: not determined by the data.</p>")
    return "\n".join(lines) + "\n"


def _latex_escape(text: str) -> str:
    for a, b in (("\\", r"\textbackslash{}"), ("_", r"\_"), ("&", r"\&"), ("%", r"\%"), ("#", r"\#"), ("$", r"\$")):
        text = text.replace(a, b)
    return text


def _latex_name(name: str) -> str:
    base, _, sub = name.partition("_")
    symbol = _LATEX_NAMES.get(name) or _LATEX_NAMES.get(base, base)
    return f"${symbol}_{{{sub}}}$" if sub else f"${symbol}$"


def table_latex(records) -> str:
    columns = parameter_columns(records)
    lines = [r"\begin{tabular}{lll" + "r" * (len(columns) + 2) + "}", r"\hline",
             " & ".join(["fabric", "model", "side", *map(_latex_name, columns), r"$\log_{10}$ RMS", "points"])
             + r" \\", r"\hline"]
    for row in rows(records):
        cells = [_latex_escape(row["fabric"]), _latex_escape(row["model"]), row["side"]]
        for name in columns:
            cell = _cell(row, name, pm=r" \pm ", missing="--", fixed="")
            fixed = row[f"{name}_status"] == "fixed"
            cells.append(f"${cell}$" + (r"\textsuperscript{f}" if fixed else "") if cell != "--" else cell)
        cells += [_metric(row["log10_rms"]), _metric(row["points"])]
        lines.append(" & ".join(cells) + r" \\")
    lines += [r"\hline", r"\end{tabular}",
              r"% f: fixed, not fitted; --: not determined by the data; *: determined only in combination"]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------------------
# Renderer inputs
# ---------------------------------------------------------------------------------------
def _xml_id(text: str) -> str:
    return "".join(c if c.isalnum() or c in "_-" else "_" for c in text)


def _stock_approximation(fabric: str, transmit: float, reflect: float) -> str:
    """Stock-Mitsuba stand-in: Lambertian reflectance ``reflect``, unscattered transmittance ``transmit``."""
    # mask: a fraction 1 − opacity passes straight through (null); the rest meets the
    # two-sided diffuse of albedo ρ, so R = opacity·ρ and T = 1 − opacity
    opacity = float(np.clip(1.0 - transmit, 1e-6, 1.0))
    albedo = float(np.clip(reflect / opacity, 0.0, 1.0))
    return (f'<bsdf type="mask" id="{_xml_id(fabric)}_stock_approximation">\n'
            f'    <float name="opacity" value="{opacity:.9g}"/>\n'
            f'    <bsdf type="twosided"><bsdf type="diffuse"><rgb name="reflectance" value="{albedo:.9g}"/></bsdf>'
            '</bsdf>\n'
            "</bsdf>")


def mitsuba_snippet(records, base=None) -> str:
    """Mitsuba 3 XML fragment (see the module docstring for what it holds).

    The PARAMS.json paths are written absolute, or relative to the folder ``base`` (for a
    fragment that travels with its PARAMS.json, as in a catalogue's downloads).
    """
    normal = np.array([[0.0, 0.0, 1.0]])
    parts = ["<!-- weave-sim export: the fitted BSSTDFs for the weave_bsstdf plugin (import render to register it); "
             "each *_stock_approximation (mask over a two-sided diffuse) loads in stock Mitsuba 3. -->"]
    fabrics = {}
    for record in records:
        sides = fabrics.setdefault(record.fabric, {})
        if record.side not in sides:
            sides[record.side] = (record, float(np.clip(record.fitted.hemispherical(normal)[0], 0.0, 1.0)))
    for fabric, sides in fabrics.items():
        files = "\n".join(f'    <string name="{role}" value="{_written_path(sides[side][0].path, base)}"/>'
                          for side, role in (("T", "transmission"), ("R", "reflection")) if side in sides)
        parts.append(f'<bsdf type="weave_bsstdf" id="{_xml_id(fabric)}">\n{files}\n</bsdf>')
        parts.append(_stock_approximation(fabric, *(sides[side][1] if side in sides else 0.0 for side in ("T", "R"))))
    return "\n".join(parts) + "\n"


def _written_path(path, base) -> str:
    path = Path(path).resolve()
    return str(path) if base is None else os.path.relpath(path, Path(base).resolve())


def export_klems(records, path, reflection_back=None, solar=None, facts=None, name: str | None = None,
                 manufacturer: str = "weave-sim"):
    """Write the Klems XML for one transmission fit and optionally a reflection fit (front, and back).

    The file is what WINDOW writes (:func:`fit.klems.klems_xml`): both bands, the four
    blocks each (transmission only without a reflection fit), and a ``Material`` block
    with the fabric's name, the tile's thickness, its openness and WINDOW's woven-shade
    estimates of the thermal IR properties (:meth:`fit.klems.KlemsMaterial.woven`). The
    ballistic (unscattered) part, which a fit to a simulated sweep leaves out, is added
    on the transmission diagonals from ``facts`` (found by
    :func:`weave_sim.twin.klems_fabric.fabric_for_export`, which rebuilds the sweep's tile).

    Parameters
    ----------
    records : list of Record
        Exactly one with side T, at most one with side R.
    path : str or Path
    reflection_back : Record, optional
        A reflection fit of the back face (fitted to a back block, turned-over frame).
    solar : list of Record, optional
        Fits (one T, at most one R) of a solar-band simulation; default: the solar band
        is the visible one (the simulation is grey).
    facts : fit.klems_fabric.ExportFabric, optional
        The fabric's name, thickness, openness and T_b per patch (default: none known, the
        file holds the fitted model only).
    name, manufacturer : str, optional
        The ``Material`` names (default: the draft's title, ``weave-sim``).

    Returns
    -------
    (fit.klems.KlemsBSDF, fit.klems_fabric.ExportFabric)
        The blocks written, and the fabric facts with their warnings.
    """
    from fit.klems import KlemsMaterial
    from fit.klems_fabric import ExportFabric

    t, r = _klems_pair(records, "--format klems")
    facts = facts or ExportFabric(name=t.fabric, warnings=[
        "no fabric facts given: the ballistic (unscattered) part and the thickness are unknown"])
    if facts.thickness_mm is None:
        facts.warnings.append("the thickness is unknown (no tile): Thickness 0 mm is written")
    material = KlemsMaterial.woven(name or facts.name or t.fabric, manufacturer, facts.thickness_mm or 0.0,
                                   facts.openness)
    solar_spec = None
    if solar:
        st, sr = _klems_pair(solar, "--solar")
        solar_spec = dict(model=st.fitted.model, params=st.fitted.params,
                          reflection=(sr.fitted.model, sr.fitted.params) if sr else None)
    describe = "; ".join(f"{rec.side}: {rec.model} {rec.fitted.values} from {rec.path}"
                         for rec in (t, r, reflection_back) if rec is not None)
    bands = ("solar band: " + ", ".join(rec.path for rec in solar)) if solar else \
        "solar band = visible band (grey simulation: one albedo, sigma_t and g for all wavelengths)"
    comment = (f"weave-sim export, patch-averaged Klems full basis; {describe}; {facts.note or 'no ballistic part'}; "
               f"{bands}; thermal IR values are estimates (not simulated): emissivity 0.9 (1 - openness), "
               "TIR = openness, conductivity 0.15 W/m K")
    bsdf = write_klems(path, t.fitted.model, t.fitted.params,
                       reflection=(r.fitted.model, r.fitted.params) if r else None,
                       reflection_back=(reflection_back.fitted.model, reflection_back.fitted.params)
                       if reflection_back else None,
                       ballistic=facts.ballistic, solar=solar_spec, material=material, comment=comment)
    worst = max((v, band, face) for band, faces in bsdf.meta["energy_excess"].items() for face, v in faces.items())
    if worst[0] > 1e-9:
        facts.warnings.append(f"the fitted models send out up to {1 + worst[0]:.3f} times the incident light "
                              f"({worst[1]} band, {worst[2]} face) at incidences the sweep does not cover: those "
                              "columns are scaled to T + R = 1")
    return bsdf, facts


def klems_source(records) -> tuple[str, str | None]:
    """(the data file, the PARAMS.json) of the transmission fit of a Klems export's records."""
    t, _ = _klems_pair(records, "--format klems")
    source = t.doc.get("source", {})
    return (source.get("file", "") if isinstance(source, dict) else ""), t.path


def _klems_pair(records, section: str):
    """The one transmission record and the optional reflection record of a Klems export."""
    by_side = {"T": [r for r in records if r.side == "T"], "R": [r for r in records if r.side == "R"]}
    if len(by_side["T"]) != 1 or len(by_side["R"]) > 1:
        raise InputError(f"klems export needs exactly one transmission fit and at most one reflection fit, got "
                         f"{len(by_side['T'])} T and {len(by_side['R'])} R", section=section)
    return by_side["T"][0], (by_side["R"][0] if by_side["R"] else None)


def export_text(records, fmt: str) -> str:
    """The text of a table or Mitsuba export."""
    writers = {"csv": table_csv, "json": table_json, "md": table_markdown, "latex": table_latex,
               "html": table_html, "mitsuba": mitsuba_snippet}
    if fmt not in writers:
        raise InputError(f"unknown format {fmt!r}; choose one of {', '.join(FORMATS)}", section="--format")
    return writers[fmt](records)
