"""Design studies: which sheath designs to run, on which anatomies and fibers, under which
coverage protocol, and (for `optimize`) which ranges to search.

A study file is TOML with lengths in mm and angles in deg, as in a design file
(models.sheath.design); inside, the designs are SI::

    [study]
    name = "notch-study"        # default: the file's name without .toml; letters, digits, . _ -
    protocol = "paper"          # "paper" (default) or "strict"
    configs = 2000              # configurations per run (default 10000), as coverage --configs
    rays = 500                  # rays per configuration (default 1000), as coverage --rays
    seeds = [1, 2, 3]           # or an integer N: seeds 1..N (default 1: seed 1 alone)
    fibers = ["steerable", "angled:30"]   # default both: ["traditional", "steerable"]; angled:DEG too
    anatomies = ["phantom-1", "all-shared"]   # default both phantoms
    target_regions = ["ventricles", "vocal_folds_inferior"]   # optional, for optimize
    baseline = "precurved"      # the design every other is compared with, seed by seed
                                # (default: the one equal to the base design, else the first)

    [grid]                      # every combination of the lists
    "sheath.n_notches" = [8, 10, 12]
    "sheath.notch_height_mm" = [0.15, 0.19, 0.23]

    [[design]]                  # explicit designs, any number, beside the grid
    label = "precurved"         # default "design-N", N its place among the [[design]]s from 1
    [design.sheath]             # tables as in a design file
    precurvature_deg = 10

    [search]                    # for optimize: the range of each design key, in file units
    "sheath.n_notches" = { low = 6, high = 14, step = 1 }      # integer keys: step 1 by default
    "sheath.notch_height_mm" = { low = 0.10, high = 0.30 }     # also log = true (not with step)

Rules:

- Design keys are "table.key" of a design file: sheath.*, fiber.*, traditional_fiber.*
  (see `design_keys`). A key may be quoted ("sheath.n_notches"), dotted
  (sheath.n_notches) or in a sub-table ([grid.sheath]).
- Every design, grid point or explicit, is applied over the protocol's base design, as
  `coverage` does: models.sheath.design.LAB_DESIGN for "paper", Design() for "strict". Values
  go through the design file's parser: its units, checks and messages.
- `designs`: the grid points in file order (the first key varies slowest), labelled
  "n_notches=8, notch_height_mm=0.15" (the whole "table.key" where two tables share a
  key name), then the explicit designs in file order. A design equal to an earlier one
  is dropped and the earlier label kept (e.g. a [[design]] that repeats a grid point).
  The same file always gives the same labels in the same order.
- No [grid] and no [[design]]: the paper design alone (the base design), label "paper".
- `anatomies`: a built-in phantom, "all-shared" (every folder of the shared data root
  that holds an anatomy.toml, sorted by name), the id of one shared folder
  ("larynx2_c2"), or a folder with an anatomy.toml (relative to the study file). Folders
  are kept as absolute paths; one named twice is kept once.
- configs, rays and seeds are bounded as for `coverage` (models.run_limits), and the
  runs, designs x anatomies x fibers x seeds, to run_limits.STUDY_RUNS.
- Every bad value is refused with one line (ParameterError; InputFileError for a file
  that cannot be read or is not TOML) naming the file, the key and what is allowed.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from functools import cache
import itertools
import math
from pathlib import Path
import re
from typing import Any

import tomli_w

from larynx_sim.models.anatomy.loader import TOML_NAME
from larynx_sim.models.anatomy.phantom import PHANTOM_NAMES
from larynx_sim.models.anatomy.surfaces import REGION_NAMES
from larynx_sim.models.endoscope.instrument_choice import INSTRUMENT_HELP, parse_instrument
from larynx_sim.models.errors import ParameterError
from larynx_sim.models.files.input_files import parse_toml, read_text
from larynx_sim.models.run_limits import CONFIG_RAYS, LIMITS, SEED_END, STUDY_RUNS
from larynx_sim.models.sheath.design import LAB_DESIGN, Design, design_from_toml

TABLES = ("study", "grid", "design", "search")
STUDY_KEYS = ("name", "protocol", "configs", "rays", "seeds", "fibers", "anatomies", "target_regions", "baseline")
PROTOCOLS = ("paper", "strict")
FIBERS = ("traditional", "steerable")  # the coverage command's default order
ALL_SHARED = "all-shared"
RANGE_KEYS = ("low", "high", "step", "log")
DEFAULTS = {"name": "study", "protocol": "paper", "configs": 10_000, "rays": 1_000, "seeds": 1,
            "fibers": list(FIBERS), "anatomies": list(PHANTOM_NAMES), "target_regions": [], "baseline": None}
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}")
_LABEL_CHARS = 100


@dataclass(frozen=True)
class DesignPoint:
    """One design of a study: its label, the design (SI) and the values of the grid's
    keys in file units ("sheath.notch_height_mm" -> 0.15); for an explicit design, its
    own values of those keys, so that plots can place it."""

    label: str
    design: Design
    swept: dict[str, float]


@dataclass(frozen=True)
class Study:
    """A parsed study file (see the module docstring); designs SI, `swept_keys` and
    `search` in file units. search: design key -> (low, high, step or None, log)."""

    name: str
    source: str
    designs: tuple[DesignPoint, ...]
    swept_keys: tuple[str, ...]
    anatomies: tuple[str, ...]
    fibers: tuple[str, ...]
    protocol: str
    configs: int
    rays: int
    seeds: tuple[int, ...]
    target_regions: tuple[str, ...]
    search: dict[str, tuple]
    base: Design
    baseline: str = ""  # the label of the design the others are compared with

    @property
    def n_jobs(self) -> int:
        """Coverage runs of the study: designs x anatomies x fibers x seeds."""
        return len(self.designs) * len(self.anatomies) * len(self.fibers) * len(self.seeds)


# --- design keys -------------------------------------------------------------------------------------------------


@cache
def design_keys() -> dict[str, bool]:
    """Every design-file key as "table.key" (file units), in file order -> whether it is an integer."""
    base = Design()
    keys = {}
    for part in (getattr(base, f.name) for f in fields(Design)):
        for key in part.KEYS.values():
            keys[f"{part.SECTION}.{key.toml}"] = key.integer
    return keys


def _design_tables() -> tuple[str, ...]:
    return tuple(dict.fromkeys(key.split(".")[0] for key in design_keys()))


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _check_design_key(key: str, where: str) -> None:
    if key not in design_keys():
        raise ParameterError(f"{where}: {key!r} is not a design key; allowed: {', '.join(design_keys())}")


def apply_design_keys(base: Design, values: dict[str, float], source: str) -> Design:
    """`base` with design keys ("sheath.n_notches" -> 8, "sheath.notch_height_mm" -> 0.15:
    file units) changed, through the design file's parser (its units, checks and
    messages); `source` starts every message."""
    tables: dict[str, dict[str, Any]] = {}
    for key, value in values.items():
        _check_design_key(key, source)
        if not _is_number(value):
            raise ParameterError(f"{source}: {key} = {value!r} is not allowed: must be a number")
        table, name = key.split(".", 1)
        tables.setdefault(table, {})[name] = value
    try:
        return design_from_toml(tomli_w.dumps(tables), source, base)
    except ParameterError as exc:
        message = str(exc)
        raise ParameterError(message if message.startswith(source) else f"{source}: {message}") from None


def _flat_keys(table: dict[str, Any], where: str) -> dict[str, Any]:
    """A table of design keys with sub-tables ([grid.sheath], unquoted sheath.key) flattened
    to "table.key"; every key checked."""
    flat: dict[str, Any] = {}
    for name, value in table.items():
        if name in _design_tables() and isinstance(value, dict):
            items = {f"{name}.{key}": inner for key, inner in value.items()}
        else:
            items = {name: value}
        for key, inner in items.items():
            _check_design_key(key, where)
            if key in flat:
                raise ParameterError(f"{where}: {key} is given twice: give each design key once")
            flat[key] = inner
    return flat


def _design_values(design: Design, keys: tuple[str, ...]) -> dict[str, float]:
    """The values of `keys` in `design`, file units (a key left unset, None, is left out)."""
    tables = design.to_toml_tables()
    values = {}
    for key in keys:
        table, name = key.split(".", 1)
        if name in tables.get(table, {}):  # an empty [angled_fiber] is left out
            values[key] = tables[table][name]
    return values


# --- grid and explicit designs -----------------------------------------------------------------------------------


def _show(value: Any) -> str:
    """A grid value as it reads in a label: 8, 0.15."""
    return repr(value) if isinstance(value, float) else str(value)


def _short_names(keys: list[str]) -> dict[str, str]:
    """Each key's name in labels: the part after the table, unless two tables share it."""
    tails = [key.split(".", 1)[1] for key in keys]
    return {key: tail if tails.count(tail) == 1 else key for key, tail in zip(keys, tails)}


def _grid_lists(doc: dict, source: str) -> dict[str, list]:
    """The [grid]'s key -> list of values, checked for shape (not yet for the design)."""
    table = doc.get("grid")
    if table is None:
        return {}
    if not isinstance(table, dict):
        raise ParameterError(f"{source}: grid must be one table [grid] of design keys with lists of values")
    lists = _flat_keys(table, f"{source}: [grid]")
    if not lists:
        raise ParameterError(f"{source}: [grid] has no keys: give design keys with lists of values, or leave it out")
    for key, values in lists.items():
        if not isinstance(values, list) or not values:
            raise ParameterError(f"{source}: [grid] {key} = {values!r} is not allowed: must be a non-empty list")
        repeated = next((v for i, v in enumerate(values) if v in values[:i]), None)
        if repeated is not None:
            raise ParameterError(f"{source}: [grid] {key} lists {repeated!r} twice: give each value once")
    size = math.prod(len(values) for values in lists.values())
    if size > STUDY_RUNS:
        raise ParameterError(f"{source}: [grid] has {size} points: at most {STUDY_RUNS}")
    return lists


def _grid_points(lists: dict[str, list], base: Design, source: str) -> list[DesignPoint]:
    """Every combination of the grid's lists, the first key varying slowest (none without a grid)."""
    if not lists:
        return []
    names = _short_names(list(lists))
    points = []
    for combination in itertools.product(*lists.values()):
        swept = dict(zip(lists, combination))
        label = ", ".join(f"{names[key]}={_show(value)}" for key, value in swept.items())
        design = apply_design_keys(base, swept, f"{source}: [grid] point {label!r}")
        points.append(DesignPoint(label, design, swept))
    return points


def _label(value: Any, where: str) -> str:
    if not isinstance(value, str) or not value.strip() or not value.isprintable() or len(value) > _LABEL_CHARS:
        raise ParameterError(f"{where}: label = {value!r} is not allowed: must be a non-empty printable string "
                             f"of at most {_LABEL_CHARS} characters")
    return value


def _explicit_point(entry: Any, number: int, base: Design, source: str) -> DesignPoint:
    """The `number`-th [[design]] (from 1) over `base`."""
    if not isinstance(entry, dict):
        raise ParameterError(f"{source}: design {number} = {entry!r} is not allowed: must be a table [[design]]")
    label = _label(entry.get("label", f"design-{number}"), f"{source}: [[design]] {number}")
    where = f"{source}: [[design]] {label!r}"
    allowed = ("label",) + _design_tables()
    unknown = [key for key in entry if key not in allowed]
    if unknown:
        raise ParameterError(f"{where} has unknown key {unknown[0]!r}; allowed: {', '.join(allowed)} "
                             "(tables as in a design file, e.g. [design.sheath])")
    values = {}
    for table in _design_tables():
        part = entry.get(table, {})
        if not isinstance(part, dict):
            raise ParameterError(f"{where}: {table} = {part!r} is not allowed: must be a table [design.{table}]")
        values.update({f"{table}.{key}": value for key, value in part.items()})
    return DesignPoint(label, apply_design_keys(base, values, where), {})


def _explicit_points(doc: dict, base: Design, source: str) -> list[DesignPoint]:
    entries = doc.get("design", [])
    if not isinstance(entries, list):
        raise ParameterError(f"{source}: design must be an array of tables: write [[design]], not [design]")
    return [_explicit_point(entry, number, base, source) for number, entry in enumerate(entries, 1)]


def _unique(points: list[DesignPoint], source: str) -> tuple[DesignPoint, ...]:
    """`points` without designs equal to an earlier one; a label used twice is refused."""
    labels: set[str] = set()
    kept: dict[Design, DesignPoint] = {}
    for point in points:
        if point.label in labels:
            raise ParameterError(f"{source}: design label {point.label!r} is used twice: labels must be unique")
        labels.add(point.label)
        kept.setdefault(point.design, point)
    return tuple(kept.values())


def _designs(doc: dict, base: Design, source: str) -> tuple[tuple[DesignPoint, ...], tuple[str, ...]]:
    """The study's designs (grid points, then explicit ones) and the grid's keys."""
    lists = _grid_lists(doc, source)
    keys = tuple(lists)
    explicit = [DesignPoint(p.label, p.design, _design_values(p.design, keys))
                for p in _explicit_points(doc, base, source)]
    points = _grid_points(lists, base, source) + explicit
    if not points:
        points = [DesignPoint("paper", base, {})]
    return _unique(points, source), keys


# --- the [study] table -------------------------------------------------------------------------------------------


def _int_in(value: Any, low: int, high: int, where: str) -> int:
    if not _is_int(value) or not low <= value <= high:
        raise ParameterError(f"{where} = {value!r} is not allowed: must be an integer in [{low}, {high}]")
    return value


def _choices(value: Any, allowed: tuple[str, ...], where: str, empty: bool = False) -> tuple[str, ...]:
    """A list of names, each one of `allowed`, each once (empty only if `empty`)."""
    if not isinstance(value, list) or (not value and not empty):
        size = "a" if empty else "a non-empty"
        raise ParameterError(f"{where} = {value!r} is not allowed: must be {size} list of: {', '.join(allowed)}")
    for i, name in enumerate(value):
        if not isinstance(name, str) or name not in allowed:
            raise ParameterError(f"{where}: {name!r} is not allowed: one of {', '.join(allowed)}")
        if name in value[:i]:
            raise ParameterError(f"{where} lists {name!r} twice: give each once")
    return tuple(value)


def _fibers(value: Any, where: str) -> tuple[str, ...]:
    """A non-empty list of instruments (models.endoscope.instrument_choice: "steerable",
    "traditional", "angled:30"), canonical names, each once."""
    if not isinstance(value, list) or not value:
        raise ParameterError(f"{where} = {value!r} is not allowed: must be a non-empty list of: {INSTRUMENT_HELP}")
    names = []
    for name in value:
        if not isinstance(name, str):
            raise ParameterError(f"{where}: {name!r} is not allowed: one of {INSTRUMENT_HELP}")
        try:
            canonical = parse_instrument(name).name
        except ParameterError as error:
            raise ParameterError(f"{where}: {str(error).removeprefix('--fiber ')}") from None
        if canonical in names:
            raise ParameterError(f"{where} lists {name!r} twice: give each once")
        names.append(canonical)
    return tuple(names)


def _seeds(value: Any, where: str) -> tuple[int, ...]:
    """An integer N (seeds 1..N) or a list of distinct seeds in [0, 2^32)."""
    if _is_int(value):
        return tuple(range(1, _int_in(value, 1, LIMITS["seeds"], where) + 1))
    if not isinstance(value, list) or not 1 <= len(value) <= LIMITS["seeds"]:
        raise ParameterError(f"{where} = {value!r} is not allowed: must be an integer N in [1, {LIMITS['seeds']}] "
                             f"(seeds 1..N) or a list of 1 to {LIMITS['seeds']} seeds")
    for i, seed in enumerate(value):
        if not _is_int(seed) or not 0 <= seed < SEED_END:
            raise ParameterError(f"{where}: {seed!r} is not allowed: each seed must be an integer in [0, 2^32)")
        if seed in value[:i]:
            raise ParameterError(f"{where} lists {seed} twice: give each seed once")
    return tuple(value)


def _name(value: Any, where: str) -> str:
    if not isinstance(value, str) or not _NAME.fullmatch(value):
        raise ParameterError(f"{where} = {value!r} is not allowed: 1 to 100 letters, digits, '.', '_' or '-', "
                             "starting with a letter or digit")
    return value


def _settings(doc: dict, source: str) -> dict[str, Any]:
    """The [study] table with its defaults; keys checked, values not yet."""
    table = doc.get("study", {})
    if not isinstance(table, dict):
        raise ParameterError(f"{source}: study must be a table [study]")
    unknown = [key for key in table if key not in STUDY_KEYS]
    if unknown:
        raise ParameterError(f"{source}: [study] has unknown key {unknown[0]!r}; allowed: {', '.join(STUDY_KEYS)}")
    name = DEFAULTS["name"] if source.startswith("<") else Path(source).name.removesuffix(".toml")
    return {**DEFAULTS, "name": name, **table}


# --- anatomies ---------------------------------------------------------------------------------------------------


def default_shared_root() -> Path | None:
    """../shared/data/larynx beside the working folder or beside this checkout, None if absent."""
    for root in (Path.cwd(), Path(__file__).resolve().parents[1]):
        candidate = root.parent / "shared" / "data" / "larynx"
        if candidate.is_dir():
            return candidate
    return None


def _shared_folders(root: Path | None, where: str) -> list[str]:
    """Every folder of the shared root that holds an anatomy.toml, sorted by name."""
    if root is None or not root.is_dir():
        found = "none found beside the working folder or this checkout" if root is None else f"{root} is no folder"
        raise ParameterError(f"{where}: {ALL_SHARED!r} needs the shared data folder ../shared/data/larynx ({found})")
    folders = sorted(p for p in root.iterdir() if (p / TOML_NAME).is_file())
    if not folders:
        raise ParameterError(f"{where}: {ALL_SHARED!r}: the shared data folder {root} has no anatomy folders "
                             f"(folders with {TOML_NAME})")
    return [str(p.resolve()) for p in folders]


def _anatomy(spec: Any, folder: Path, root: Path | None, where: str) -> list[str]:
    """One anatomies entry as phantom ids or absolute folders."""
    if not isinstance(spec, str) or not spec:
        raise ParameterError(f"{where}: {spec!r} is not allowed: must be a phantom id, {ALL_SHARED!r} or a folder")
    if spec in PHANTOM_NAMES:
        return [spec]
    if spec == ALL_SHARED:
        return _shared_folders(root, where)
    path = folder / Path(spec).expanduser()
    if not path.exists() and root is not None and "/" not in spec and (root / spec / TOML_NAME).is_file():
        path = root / spec
    if path.is_dir() and (path / TOML_NAME).is_file():
        return [str(path.resolve())]
    if path.is_dir():
        raise ParameterError(f"{where}: {spec!r} is not allowed: the folder {path} has no {TOML_NAME}")
    shared = f"a shared anatomy id (a folder of {root})" if root is not None else "a shared anatomy id"
    raise ParameterError(f"{where}: {spec!r} is not allowed: not a built-in phantom ({', '.join(PHANTOM_NAMES)}), "
                         f"{ALL_SHARED!r}, {shared} nor a folder with an {TOML_NAME} ({path} does not exist"
                         f"{'' if not path.exists() else ' as a folder'})")


def _anatomies(value: Any, folder: Path, root: Path | None, where: str) -> tuple[str, ...]:
    if not isinstance(value, list) or not value:
        raise ParameterError(f"{where} = {value!r} is not allowed: must be a non-empty list of phantom ids, "
                             f"{ALL_SHARED!r}, shared anatomy ids or folders")
    out: dict[str, None] = {}
    for spec in value:
        out.update(dict.fromkeys(_anatomy(spec, folder, root, where)))
    return tuple(out)


# --- search ------------------------------------------------------------------------------------------------------


def _bound(spec: dict, name: str, integer: bool, where: str) -> float:
    value = spec[name]
    kind = "an integer" if integer else "a finite number"
    if not _is_number(value) or not math.isfinite(value) or (integer and not float(value).is_integer()):
        raise ParameterError(f"{where}.{name} = {value!r} is not allowed: must be {kind}")
    return int(value) if integer else float(value)


def _range(key: str, spec: Any, base: Design, where: str) -> tuple:
    """(low, high, step or None, log) of one [search] key, file units."""
    if not isinstance(spec, dict):
        raise ParameterError(f"{where} = {spec!r} is not allowed: must be a table {{ low = ..., high = ... }} "
                             "(optional step, log)")
    unknown = [name for name in spec if name not in RANGE_KEYS]
    if unknown or "low" not in spec or "high" not in spec:
        what = f"has unknown key {unknown[0]!r}" if unknown else "needs low and high"
        raise ParameterError(f"{where} {what}; allowed: {', '.join(RANGE_KEYS)} (low and high required)")
    integer = design_keys()[key]
    low, high = _bound(spec, "low", integer, where), _bound(spec, "high", integer, where)
    if not low < high:
        raise ParameterError(f"{where}: low = {low:g}, high = {high:g} is not allowed: must have low < high")
    log = spec.get("log", False)
    if not isinstance(log, bool):
        raise ParameterError(f"{where}.log = {log!r} is not allowed: must be true or false")
    step = _step(spec, integer, log, high - low, where)
    if log and not low > 0:
        raise ParameterError(f"{where}.low = {low:g} is not allowed with log = true: must be > 0")
    for name, value in (("low", low), ("high", high)):
        apply_design_keys(base, {key: value}, f"{where}.{name}")
    return low, high, step, log


def _step(spec: dict, integer: bool, log: bool, span: float, where: str) -> float | None:
    """The range's step: None (continuous) or in (0, high - low]; integer keys: an integer, 1 by default."""
    if "step" not in spec:
        return 1 if integer else None
    step = _bound(spec, "step", integer, where)
    if not 0 < step <= span:
        raise ParameterError(f"{where}.step = {step:g} is not allowed: must be in (0, high - low = {span:g}]")
    if log and (not integer or step != 1):
        allowed = "integer keys: step 1 only" if integer else "give step or log, not both"
        raise ParameterError(f"{where}: step = {step:g} with log = true is not allowed: {allowed}")
    return step


def _search(doc: dict, base: Design, source: str) -> dict[str, tuple]:
    table = doc.get("search", {})
    if not isinstance(table, dict):
        raise ParameterError(f"{source}: search must be a table [search] of design keys with ranges")
    ranges = _flat_keys(table, f"{source}: [search]")
    return {key: _range(key, spec, base, f"{source}: [search] {key}") for key, spec in ranges.items()}


# --- the study ---------------------------------------------------------------------------------------------------


def _check_tables(doc: dict, source: str) -> None:
    unknown = [name for name in doc if name not in TABLES]
    if unknown:
        raise ParameterError(f"{source}: unknown table or key {unknown[0]!r}; allowed: [study], [grid], "
                             "[[design]], [search]")


def _check_jobs(study: Study) -> Study:
    if study.n_jobs > STUDY_RUNS:
        raise ParameterError(f"{study.source}: {len(study.designs)} designs x {len(study.anatomies)} anatomies x "
                             f"{len(study.fibers)} fibers x {len(study.seeds)} seeds = {study.n_jobs} runs is not "
                             f"allowed: at most {STUDY_RUNS} runs per study")
    return study


def study_from_toml(text: str, source: str = "<string>", shared_root: Path | None = None,
                    folder: Path | None = None) -> Study:
    """Parse a study (module docstring). shared_root: where "all-shared" and shared ids
    look (default: `default_shared_root()`); folder: where relative anatomy folders are
    (default: the current folder)."""
    doc = parse_toml(text, source)
    _check_tables(doc, source)
    s = _settings(doc, source)
    where = f"{source}: [study]"
    protocol = s["protocol"]
    if protocol not in PROTOCOLS:
        raise ParameterError(f"{where} protocol = {protocol!r} is not allowed: one of {', '.join(PROTOCOLS)}")
    configs = _int_in(s["configs"], 1, LIMITS["configs"], f"{where} configs")
    rays = _int_in(s["rays"], 1, LIMITS["rays"], f"{where} rays")
    if configs * rays > CONFIG_RAYS:
        raise ParameterError(f"{where} configs = {configs} x rays = {rays} is not allowed: at most "
                             f"{CONFIG_RAYS:.0e} rays per run")
    base = LAB_DESIGN if protocol == "paper" else Design()
    designs, swept_keys = _designs(doc, base, source)
    root = default_shared_root() if shared_root is None else Path(shared_root)
    study = Study(
        name=_name(s["name"], f"{where} name"), source=source, designs=designs, swept_keys=swept_keys,
        anatomies=_anatomies(s["anatomies"], Path.cwd() if folder is None else Path(folder), root,
                             f"{where} anatomies"),
        fibers=_fibers(s["fibers"], f"{where} fibers"), protocol=protocol, configs=configs, rays=rays,
        seeds=_seeds(s["seeds"], f"{where} seeds"),
        target_regions=_choices(s["target_regions"], REGION_NAMES, f"{where} target_regions", empty=True),
        search=_search(doc, base, source), base=base, baseline=_baseline(s["baseline"], designs, base, where))
    return _check_jobs(study)


def _baseline(label, designs: tuple[DesignPoint, ...], base: Design, where: str) -> str:
    """The comparison design's label: the one named, else the one equal to the base
    design, else the first."""
    labels = [p.label for p in designs]
    if label is None:
        return next((p.label for p in designs if p.design == base), labels[0])
    if not isinstance(label, str) or label not in labels:
        raise ParameterError(f"{where} baseline = {label!r} is not allowed: one of the study's design labels "
                             f"({', '.join(labels[:8])}{', ...' if len(labels) > 8 else ''})")
    return label


def load_study(path: str | Path, shared_root: Path | None = None) -> Study:
    """Read a study file; relative anatomy folders are relative to it. Designs are not
    warned about one by one (a study spans the feasible edge on purpose): `sweep` and
    `optimize` assess each (models.sheath.feasibility) and report the reasons in their table."""
    return study_from_toml(read_text(path, "study file"), str(path), shared_root, Path(path).parent)
