"""The pages' Jinja2 templates (``templates/`` beside this module), autoescaped."""

from __future__ import annotations

import functools

import jinja2


@functools.cache
def environment() -> jinja2.Environment:
    """The environment that loads the package's templates; every ``{{ }}`` is
    HTML-escaped unless the value is marked safe (``markupsafe.Markup``)."""
    env = jinja2.Environment(loader=jinja2.PackageLoader("cagetrack.report", "templates"),
                             autoescape=True, undefined=jinja2.StrictUndefined,
                             keep_trailing_newline=True)
    env.filters["cell"] = cell_text
    return env


def render(template: str, /, **context) -> str:
    """The package's template ``template`` (e.g. ``"report.html"``) rendered with
    ``context``."""
    return environment().get_template(template).render(**context)


def cell_text(value) -> str:
    """A table cell's text: floats with four significant digits, the rest as str."""
    return f"{value:.4g}" if isinstance(value, float) else str(value)
