"""mkdocs hooks of the docs site (mkdocs.yml ``hooks:``).

The docstrings use Sphinx roles (``:class:`SWMEnv```, ``:func:`evaluate```), which
mkdocstrings' Google-style renderer leaves as text (":class:" before the code). This drops the
role and keeps the code, on every page, after it is rendered to HTML, and fills the docstring
templates that the package fills at import (``{OBS_TABLES}``, ``{ARGUMENTS}``)."""

from __future__ import annotations

import re

ROLE = re.compile(r":(?:py:)?(?:mod|class|func|meth|data|attr|obj|exc|const|ref|term):(<code>)")


def _tables() -> dict[str, str]:
    # the docstring templates that swm_gym.envs.gym_envs fills at import (SWMEnv.__doc__);
    # mkdocstrings reads the source, so the site fills them here from the same functions
    from swm_gym.envs.config import TaskConfig
    from swm_gym.envs.layout import markdown_table
    from swm_gym.envs.options import options_table

    return {
        "{OBS_TABLES}": "\n\n".join(markdown_table(m) for m in ("full", "orientation")),
        "{ARGUMENTS}": options_table(TaskConfig),
    }


def _fill(html: str) -> str:
    import markdown

    for hole, md in _tables().items():
        if hole in html:
            rendered = markdown.markdown(md, extensions=["tables"])
            html = html.replace(f"<p>{hole}</p>", rendered).replace(hole, rendered)
    return html


def on_page_content(html: str, **_kw) -> str:
    return _fill(ROLE.sub(r"\1", html))
