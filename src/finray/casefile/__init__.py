"""Case files: a whole coupled run described in human-readable TOML.

``load_case(path, overrides, quick)`` -> :class:`CaseSpec` (validated; errors are
:class:`~finray.errors.CaseError` lines naming the field) -> ``build_setup(spec)``
-> :class:`~finray.setup.CoupledSetup`. Shipped case files live beside the
Python cases in :mod:`finray.cases` (``shipped_cases()``). The schema is in
:mod:`finray.casefile.schema`; nothing in a case file is evaluated as code.
"""

from finray.casefile.build import build_grid, build_model, build_setup, build_shape, mass_properties
from finray.casefile.load import (apply_overrides, dump_case, is_case_path, load_case, parse_overrides, parse_value,
                                  read_case, shipped_case_text, shipped_cases)
from finray.casefile.schema import CaseSpec

__all__ = ["CaseSpec", "load_case", "read_case", "apply_overrides", "parse_value", "parse_overrides", "dump_case", "is_case_path",
           "shipped_cases", "shipped_case_text", "build_setup", "build_model", "build_grid", "build_shape",
           "mass_properties", "load_setup"]


def load_setup(source, overrides=None, quick: bool = False, label: str | None = None):
    """``build_setup(load_case(source, overrides, quick))``: a case file straight to a set-up.

    Errors found while building (a model, grid or time-step inconsistency) are
    raised with the case file's name in front.
    """
    from finray.errors import FinrayError

    spec = load_case(source, overrides, quick, label)
    try:
        return build_setup(spec)
    except FinrayError as exc:
        where = label or (f"case file {source}" if "\n" not in str(source) else "case file")
        raise type(exc)(f"{where}: {exc}") from None
