"""MkDocs hook: the README is the site's home page.

README.md sits at the repository root (GitHub shows it there) and links into
``docs/`` by relative paths (``docs/strength.md``, ``docs/figures/x.png``).
The site's ``index.md`` is generated from it with those links made relative to
``docs/`` (``strength.md``, ``figures/x.png``), so the front page is written
once and works in both places.
"""

from __future__ import annotations

import re
from pathlib import Path

# a Markdown link or image target that starts with docs/: ](docs/...)
DOCS_LINK = re.compile(r"\]\(docs/")


def home_markdown(readme: str) -> str:
    """README text with its ``docs/`` links made relative to the docs directory."""
    return DOCS_LINK.sub("](", readme)


def on_files(files, config):  # MkDocs event
    from mkdocs.structure.files import File

    readme = Path(config.config_file_path).resolve().parent / "README.md"
    files.append(File.generated(config, "index.md", content=home_markdown(readme.read_text(encoding="utf-8"))))
    return files
