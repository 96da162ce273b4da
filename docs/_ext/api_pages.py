"""The API reference's pages, written from the code before each build: one page per subpackage
listing every name of its ``__all__`` (autosummary then writes a page per name), so that a public
name cannot be missing from the reference."""

from __future__ import annotations

import importlib
from pathlib import Path

SUBPACKAGES = (
    "model",
    "dynamics",
    "hybrid",
    "engine",
    "maps",
    "gaits",
    "continuation",
    "control",
    "atlas",
    "io",
    "viz",
)
"""The subpackages whose ``__all__`` is the public API, bottom layer first."""
OTHER_MODULES = ("errors",)
"""Modules outside the subpackages whose ``__all__`` is public too."""
WHOLE_MODULES = ("settings",)
"""Modules documented whole on one page (the defaults and limits every layer shares)."""


def public_names(module: str) -> list[str]:
    """The ``__all__`` of ``hopper_pin.<module>``."""
    return list(importlib.import_module(f"hopper_pin.{module}").__all__)


def page(module: str) -> str:
    """The reStructuredText page of one subpackage: its docstring and an autosummary of its names."""
    full = f"hopper_pin.{module}"
    names = "\n".join(f"   {name}" for name in public_names(module))
    return (
        f"{full}\n{'=' * len(full)}\n\n"
        f".. automodule:: {full}\n   :no-members:\n\n"
        f".. currentmodule:: {full}\n\n"
        f".. autosummary::\n   :toctree: generated\n   :nosignatures:\n\n{names}\n"
    )


def index(modules: tuple[str, ...]) -> str:
    """The reference's index: the top-level names and a toctree of the subpackages."""
    import hopper_pin

    top = "\n".join(
        f"   * - ``hp.{n}``\n     - :obj:`{home(n)}`" for n in hopper_pin.__all__ if n != "__version__"
    )
    toc = "\n".join(f"   {m}" for m in (*modules, *WHOLE_MODULES))
    return (
        "API reference\n=============\n\n"
        ".. automodule:: hopper_pin\n   :no-members:\n\n"
        "The names at the top level (``import hopper_pin as hp``) are those of the subpackages:\n\n"
        f".. list-table::\n   :header-rows: 1\n\n   * - ``hp.`` name\n     - where it is documented\n{top}\n\n"
        "The subpackages, each a layer that imports only from those below it:\n\n"
        f".. toctree::\n   :maxdepth: 1\n\n{toc}\n"
    )


def home(name: str) -> str:
    """The documented home of a top-level name: the module of the subpackage that exports it."""
    import hopper_pin

    value = getattr(hopper_pin, name)
    for module in (*SUBPACKAGES, *OTHER_MODULES):
        if (
            name in public_names(module)
            and getattr(importlib.import_module(f"hopper_pin.{module}"), name) is value
        ):
            return f"hopper_pin.{module}.{name}"
    for module in WHOLE_MODULES:
        if getattr(importlib.import_module(f"hopper_pin.{module}"), name, None) is value:
            return f"hopper_pin.{module}.{name}"
    raise LookupError(f"hopper_pin.{name} is in no subpackage's __all__ (nor a module documented whole)")


def write(folder: Path) -> None:
    """Write the pages into ``folder`` (only those whose text changed, so that builds stay incremental)."""
    folder.mkdir(exist_ok=True)
    modules = (*SUBPACKAGES, *OTHER_MODULES)
    pages = {f"{m}.rst": page(m) for m in modules} | {"index.rst": index(modules)}
    for m in WHOLE_MODULES:
        full = f"hopper_pin.{m}"
        pages[f"{m}.rst"] = f"{full}\n{'=' * len(full)}\n\n.. automodule:: {full}\n   :members:\n"
    for name, text in pages.items():
        path = folder / name
        if not path.exists() or path.read_text() != text:
            path.write_text(text)
