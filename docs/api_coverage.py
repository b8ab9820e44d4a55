"""MkDocs hook: the API reference must document every name `fleet` exports.

`fleet.api.WHERE` maps each public name to the module that holds it; the reference page must
hold a `::: module.name` block for each, so a name added to the API (or moved to another
module) without its entry fails the strict build with a line naming it.
"""

import logging

log = logging.getLogger("mkdocs.hooks.api_coverage")

PAGE = "reference.md"


def on_page_markdown(markdown, page, **_):
    if page.file.src_uri != PAGE:
        return markdown
    from fleet import api

    blocks = {line.removeprefix(":::").strip() for line in markdown.splitlines()
              if line.startswith(":::")}
    for name, module in sorted(api.WHERE.items()):
        if f"{module}.{name}" not in blocks:
            log.warning(f"{PAGE}: fleet.{name} is exported but not documented "
                        f"(add a '::: {module}.{name}' block)")
    return markdown
