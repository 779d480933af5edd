"""MkDocs hook: the API reference, one page per top-level module or subpackage of icepd.

The modules are found at build time with :func:`pkgutil.iter_modules` on the
source tree (``src/icepd``), not listed by hand: today the top-level modules
(``icepd.case``, ``icepd.cli``, ...) and subpackages (``icepd.kernels``, ...),
after the layout work the stage packages, with no change here.  Each page
holds one mkdocstrings directive, ``::: icepd.NAME``; a subpackage's page
shows its submodules too.  The pages are added to the site as generated files
(``api/NAME.md``, nothing written into ``docs/``) and to the nav under
"API reference", after the pages ``mkdocs.yml`` lists.
"""

from __future__ import annotations

import pkgutil
import re
from pathlib import Path

SECTION = "API reference"
PACKAGE = "icepd"


def package_dir(config) -> Path:
    return Path(config.config_file_path).resolve().parent / "src" / PACKAGE


def api_modules(src_package: Path) -> list[tuple[str, bool]]:
    """``(name, is_package)`` of every public top-level module and subpackage in ``src_package``, sorted."""
    found = [(m.name, m.ispkg) for m in pkgutil.iter_modules([str(src_package)]) if not m.name.startswith("_")]
    return sorted(found)


def page_markdown(name: str | None, is_package: bool) -> str:
    """The page of ``icepd.NAME`` (``icepd`` itself for ``name=None``)."""
    dotted = PACKAGE if name is None else f"{PACKAGE}.{name}"
    lines = [f"# `{dotted}`", "", f"::: {dotted}", "    options:", "      show_root_heading: false"]
    if is_package and name is not None:
        lines.append("      show_submodules: true")
    return "\n".join(lines) + "\n"


def _pages(config) -> dict[str, str]:
    pages = {f"api/{PACKAGE}.md": page_markdown(None, True)}
    for name, is_package in api_modules(package_dir(config)):
        pages[f"api/{name}.md"] = page_markdown(name, is_package)
    return pages


def on_config(config):  # MkDocs event: the nav gains the API section
    nav = list(config["nav"] or [])
    entries = [
        {(PACKAGE if path == f"api/{PACKAGE}.md" else f"{PACKAGE}.{Path(path).stem}"): path} for path in _pages(config)
    ]
    config["nav"] = [item for item in nav if not (isinstance(item, dict) and SECTION in item)]
    config["nav"].append({SECTION: entries})
    return config


def on_files(files, config):  # MkDocs event: the API pages, generated in memory
    from mkdocs.structure.files import File

    for path, text in _pages(config).items():
        files.append(File.generated(config, path, content=text))
    return files


# the docstrings cross-reference in Sphinx's style (:class:`Case`); their Markdown shows the role's name
# before the code span, which this drops: ":class:<code>Case</code>" -> "<code>Case</code>"
SPHINX_ROLE = re.compile(r":(?:class|func|meth|mod|attr|data|exc|obj|const):(?=<code>)")


def on_page_content(html, page, config, files):  # MkDocs event
    if page.file.src_uri.startswith("api/"):
        return SPHINX_ROLE.sub("", html)
    return html
