"""MkDocs hook: pages made at build time from generated/.

* ``reference/contract.md``: the function contract, rendered from ``generated/manifest.json``
  (one section per model and component, a table of its functions, then each function's inputs
  and outputs). Every per-function key but ``inputs``, ``outputs`` and a name is optional, so
  the page follows the manifest as it gains or loses fields.
* ``paper/errata.md``, ``paper/equations.md``, ``paper/units.md``: the generated documents of
  ``generated/docs/``, as ``make derive`` wrote them.
* ``<!-- scenarios -->`` in a page: the table of ``a4wd1_codegen.SCENARIOS``, read from the
  package itself.

Nothing here is copied by hand: ``make docs`` after ``make derive`` shows the new contract.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

from mkdocs.exceptions import PluginError
from mkdocs.structure.files import File

#: generated/docs/<name>.md -> the page it becomes
GENERATED_PAGES = {
    "errata.md": "paper/errata.md",
    "equations.md": "paper/equations.md",
    "units.md": "paper/units.md",
}
CONTRACT_PAGE = "reference/contract.md"

_ESCAPE = re.compile(r"([\\`*_\[\]>|#])")


def _root(config: Any) -> Path:
    return Path(config["config_file_path"]).resolve().parent


def text(value: Any) -> str:
    """Plain text for a Markdown table cell: Markdown's special characters escaped, one line."""
    return _ESCAPE.sub(r"\\\1", " ".join(str(value).split())).replace("<", "&lt;")


def code(value: Any) -> str:
    return f"`{value}`"


def shape(value: Any) -> str:
    """[4, 1] -> 4, [4, 4] -> 4×4, [1, 1] -> 1 (a scalar)."""
    if not isinstance(value, (list, tuple)) or not value:
        return text(value) if value is not None else ""
    dims = [int(v) if isinstance(v, (int, float)) else v for v in value]
    if len(dims) == 2 and dims[1] == 1:
        return str(dims[0])
    return "×".join(str(d) for d in dims)


def signature(items: list[dict] | None) -> str:
    """`q` (4), `p` (9)"""
    out = []
    for item in items or []:
        s = shape(item.get("shape"))
        out.append(f"{code(item.get('name', '?'))} ({s})" if s else code(item.get("name", "?")))
    return ", ".join(out)


def _names(values: Any) -> str:
    return ", ".join(code(v) for v in values) if isinstance(values, (list, tuple)) else text(values)


#: group-level keys shown as a list of names, with their label (in this order); others are ignored
LIST_KEYS = (
    ("params", "parameter vector"),
    ("state", "state `x`"),
    ("closed_loop_state", "closed-loop state `xi`"),
    ("inputs", "inputs `tau`"),
    ("controller_state", "controller state"),
    ("controller_params", "the controller's own parameters (end of `p_ctrl`)"),
    ("joints", "joints `q_a`"),
    ("inertia_params", "inertia parameters `p_inertia`"),
    ("wheels", "wheels"),
)
FILE_KEYS = (
    ("c_source", "C source"),
    ("c_header", "C header"),
    ("c_prefix", "C symbol prefix"),
)


def render_group(name: str, group: dict, kind: str, units: dict) -> list[str]:
    lines = [f"## {code(name)}", ""]
    if group.get("description"):
        description = text(group["description"])
        lines += [description[:1].upper() + description[1:] + ".", ""]
    if kind == "component":
        lines += ["A component beside the models (`load(model=\"" + name + "\")`).", ""]
    for key, label in LIST_KEYS:
        values = group.get(key)
        if values:
            n = f" ({len(values)})" if isinstance(values, (list, tuple)) else ""
            shown = values
            if key in ("params", "inertia_params") and isinstance(values, (list, tuple)):
                local = {**units, **group.get("param_units", {}), **group.get("inertia_units", {})}
                shown = [f"{v} [{local[v]}]" if v in local else v for v in values]
            lines.append(f"* {label}{n}: {_names(shown)}")
    for key, label in FILE_KEYS:
        if group.get(key):
            lines.append(f"* {label}: {code(group[key])}")
    if group.get("c_derivative_budget"):
        lines.append(f"* derivatives generated as C up to {group['c_derivative_budget']} CasADi instructions per function")
    if group.get("assumptions"):
        lines += ["", "Assumptions:", ""]
        lines += [f"* {text(a)}" for a in group["assumptions"]]
    lines.append("")

    functions = group.get("functions") or {}
    lines += [f"{len(functions)} functions.", "",
              "| function | inputs | outputs | paper | what it computes |", "|---|---|---|---|---|"]
    for fname, fn in functions.items():
        lines.append(f"| [{code(fname)}](#{anchor(name, fname)}) | {signature(fn.get('inputs'))} | "
                     f"{signature(fn.get('outputs'))} | {text(fn.get('equation', ''))} | {text(fn.get('doc', ''))} |")
    lines.append("")
    for fname, fn in functions.items():
        lines += render_function(name, fname, fn)
    return lines


#: per-function keys rendered in their own place; any other key is listed as it is
KNOWN_FUNCTION_KEYS = {"doc", "equation", "file", "c_symbol", "n_instructions", "n_nodes", "work", "inputs", "outputs",
                       "c_derivatives", "c_derivatives_omitted"}


def anchor(group: str, fname: str) -> str:
    return f"{group}-{fname}".replace("_", "-").lower()


def render_function(group: str, fname: str, fn: dict) -> list[str]:
    lines = [f"### {code(group + '.' + fname)} {{ #{anchor(group, fname)} }}", ""]
    if fn.get("doc"):
        lines += [text(fn["doc"]), ""]
    facts = []
    if fn.get("equation"):
        facts.append(f"paper: {text(fn['equation'])}")
    if fn.get("file"):
        facts.append(f"file: {code(fn['file'])}")
    if fn.get("c_symbol"):
        facts.append(f"C symbol: {code(fn['c_symbol'])}")
    if fn.get("n_instructions") is not None:
        facts.append(f"{fn['n_instructions']} CasADi instructions")
    work = fn.get("work")
    if isinstance(work, dict) and work:
        facts.append("work arrays: " + ", ".join(f"{k} = {v}" for k, v in work.items()))
    for key, value in fn.items():  # any other field the manifest gives, shown as it is
        if key in KNOWN_FUNCTION_KEYS:
            continue
        if isinstance(value, (str, int, float)):
            facts.append(f"{text(key)}: {code(value) if isinstance(value, str) and '/' in value else text(value)}")
        elif isinstance(value, (list, tuple)) and all(isinstance(v, (str, int, float)) for v in value):
            facts.append(f"{text(key)}: {_names(value)}")
        elif isinstance(value, dict) and all(isinstance(v, (str, int, float)) for v in value.values()):
            facts.append(f"{text(key)}: " + ", ".join(f"{text(k)} = {text(v)}" for k, v in value.items()))
    if facts:
        lines += [" · ".join(facts), ""]
    rows = ["| | name | shape | meaning |", "|---|---|---|---|"]
    for item in fn.get("inputs") or []:
        rows.append(f"| in | {code(item.get('name', '?'))} | {shape(item.get('shape'))} | {text(item.get('meaning', ''))} |")
    for item in fn.get("outputs") or []:
        rows.append(f"| out | {code(item.get('name', '?'))} | {shape(item.get('shape'))} | "
                    f"{text(item.get('unit', item.get('meaning', '')))} |")
    lines += rows + [""]
    if fn.get("c_derivatives"):
        lines += ["Generated C derivatives: " + _names(fn["c_derivatives"]) + ".", ""]
    if fn.get("c_derivatives_omitted"):
        omitted = fn["c_derivatives_omitted"]
        lines += ["Left out of the C (beyond the budget): "
                  + (_names(omitted) if isinstance(omitted, (list, tuple)) else text(omitted)) + ".", ""]
    return lines


def render_contract(manifest: dict) -> str:
    lines = ["# The function contract", "",
             "Rendered from `generated/manifest.json` when the site is built: every generated function of every "
             "model and component, in the order of its inputs and outputs. The manifest is written by "
             "`make derive`; the runtime checks every file it loads against the SHA-256 the manifest records.", ""]
    facts = []
    if manifest.get("storage"):
        facts.append(f"* Storage: {text(manifest['storage'])}.")
    if manifest.get("default_model"):
        facts.append(f"* Default model: {code(manifest['default_model'])} (`generated/casadi/`, `generated/c/`); "
                     "the others in a folder of their name.")
    if manifest.get("gains"):
        facts.append(f"* `gains` ({len(manifest['gains'])}): {_names(manifest['gains'])}.")
    if manifest.get("chunk"):
        facts.append(f"* Steps per `rk4_chunk*` call: {manifest['chunk']}.")
    if manifest.get("versions"):
        facts.append("* Generated with " + ", ".join(f"{k} {v}" for k, v in manifest["versions"].items()) + ".")
    lines += facts + [""]
    # units of every parameter name the manifest knows (a component's too: the whole-body model reuses them)
    units: dict = {}
    for component in (manifest.get("components") or {}).values():
        units.update(component.get("param_units", {}))
        units.update(component.get("inertia_units", {}))
    units.update(manifest.get("param_units", {}))
    groups = [(n, g, "model") for n, g in (manifest.get("models") or {}).items()]
    default = manifest.get("default_model")
    # the default model first, then by size: each model extends the parameter vector of the one before
    groups.sort(key=lambda item: (item[0] != default, len(item[1].get("params") or ()), item[0]))
    groups += [(n, g, "component") for n, g in (manifest.get("components") or {}).items()]
    for name, group, kind in groups:
        lines += render_group(name, group, kind, units)
    return "\n".join(lines) + "\n"


def contract_markdown(root: Path) -> str:
    path = root / "generated" / "manifest.json"
    if not path.exists():
        return "# The function contract\n\n`generated/manifest.json` is missing: run `make derive`.\n"
    return render_contract(json.loads(path.read_text()))


SCENARIOS_MARK = "<!-- scenarios -->"


def scenarios_markdown() -> str:
    """The built-in scenarios, from ``a4wd1_codegen.SCENARIOS`` (the runtime is installed with the docs)."""
    try:
        from a4wd1_codegen.scenarios import SCENARIOS
    except Exception as exc:  # the page cannot be right without the package
        raise PluginError(f"docs/hooks/pages.py: cannot import a4wd1_codegen.scenarios: {exc}") from exc
    rows = ["| name | what it runs | plant | controller | duration |", "|---|---|---|---|---|"]
    for name, scn in SCENARIOS.items():
        rows.append(f"| {code(name)} | {text(getattr(scn, 'description', ''))} | {code(getattr(scn, 'plant_model', ''))} | "
                    f"{code(getattr(scn, 'controller_model', ''))} | {getattr(scn, 'duration', '')} s |")
    return "\n".join(rows)


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    if SCENARIOS_MARK in markdown:
        markdown = markdown.replace(SCENARIOS_MARK, scenarios_markdown())
    return markdown


def on_config(config: Any) -> Any:
    root = _root(config)
    for extra in (root / "generated" / "manifest.json", root / "generated" / "docs"):
        if extra.exists() and str(extra) not in config["watch"]:
            config["watch"].append(str(extra))
    return config


def on_files(files: Any, config: Any) -> Any:
    root = _root(config)
    files.append(File.generated(config, CONTRACT_PAGE, content=contract_markdown(root)))
    for source, page in GENERATED_PAGES.items():
        path = root / "generated" / "docs" / source
        content = path.read_text() if path.exists() else f"# {source}\n\nMissing: run `make derive`.\n"
        files.append(File.generated(config, page, content=content))
    return files
