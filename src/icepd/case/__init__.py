"""Stage 1 of the pipeline: the case.  Takes a TOML case file (and ``--set`` overrides), hands on a
validated, frozen :class:`Case` in SI units.

- :mod:`~icepd.case.schema`: the dataclasses, one per table, each field with its type, check, allowed
  values and doc (the case-file reference in the docs is generated from them);
- :mod:`~icepd.case.checks`: a raw dict to a :class:`Case`, every key checked before any work starts;
- :mod:`~icepd.case.shapes`: the checks of cutouts, regions and indenters;
- :mod:`~icepd.case.files`: reading files, overrides (``grid.nx=100``, ``bc.1.value=2.0``), TOML out;
- :mod:`~icepd.case.shipped`: the cases and sweeps shipped as package data, found by name
  (``load_case("fracture")``; an existing file wins), listed and copied (``icepd cases``).

Every problem raises :class:`CaseError`, whose message names the key (``grid.nx``) and what is allowed.
Overrides use dotted keys, list items by index; the value is read as a TOML value, so
``solver.kind="static"`` and ``solver.kind=static`` both work.
"""

from icepd.case.checks import case_from_dict
from icepd.case.files import apply_overrides, dump_toml, load_case, parse_override, read_case_dict
from icepd.case.schema import ARRAYS, TABLES, TOP_SCALARS, Case, CaseError

__all__ = [
    "Case",
    "CaseError",
    "load_case",
    "case_from_dict",
    "apply_overrides",
    "parse_override",
    "read_case_dict",
    "dump_toml",
    "TABLES",
    "ARRAYS",
    "TOP_SCALARS",
]
