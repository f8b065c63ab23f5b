"""Commented scenario templates (``erosion init``), shipped as text files in ``erosion_cli/scenario/templates/``.

Each template is a complete, small scenario (about 50 control intervals) that
passes ``erosion check`` and solves in seconds; its YAML comments explain every
field, its units and the sign convention of the feedback gains, and its first
line is the yaml-language-server modeline naming ``./erosion.schema.json``
(written by ``erosion schema -o erosion.schema.json``).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from ..errors import InputError, OutputExists

#: The models ``erosion init --model`` offers, in the order of its help.
MODELS = ("double_integrator", "unicycle", "linear", "expression")


def template_text(model: str) -> str:
    """The commented scenario for ``model``.

    Raises
    ------
    InputError
        For a model without a template.
    """
    if model not in MODELS:
        raise InputError("--model", f"no template for {model!r}; expected one of {', '.join(MODELS)}")
    return resources.files(__package__).joinpath("templates", f"{model}.yaml").read_text(encoding="utf-8")


def write_template(model: str, path: str | Path, overwrite: bool = False) -> Path:
    """Write the template of ``model`` to ``path``.

    Raises
    ------
    OutputExists
        If ``path`` exists and ``overwrite`` is False.
    InputError
        For a model without a template, or a ``path`` that is a folder.
    """
    path = Path(path)
    if path.is_dir():
        raise InputError(str(path), "is a folder, expected a file name for the scenario")
    if path.exists() and not overwrite:
        raise OutputExists(f"{path}: exists; pass --overwrite to replace it")
    text = template_text(model)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return path
