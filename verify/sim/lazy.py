"""Lazy re-exports for the ``__init__`` of each ``dsclab.verify`` sub-package.

A sub-package lists its public names once, each with the module that defines it;
a name is imported on first use (PEP 562), so ``import dsclab.verify.studies``
does not pull in every study's dependencies (SALib, matplotlib, Dask).

Examples
--------
>>> getattr_, dir_ = lazy_exports("dsclab.verify.sim", {"Trace": "trace"})
>>> getattr_("Trace").__name__
'Trace'
>>> getattr_("Nope")
Traceback (most recent call last):
...
AttributeError: module 'dsclab.verify.sim' has no attribute 'Nope'
>>> dir_()
['Trace']
"""

from __future__ import annotations

import importlib
from typing import Callable, Mapping

__all__ = ["lazy_exports"]


def lazy_exports(package: str, exports: Mapping[str, str]
                 ) -> tuple[Callable[[str], object], Callable[[], list[str]]]:
    """Module-level ``__getattr__`` and ``__dir__`` for ``package``.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    exports : mapping
        Public name → the submodule (relative to ``package``) that defines it.
    """
    def __getattr__(name: str) -> object:
        try:
            module = exports[name]
        except KeyError:
            raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        return getattr(importlib.import_module(f"{package}.{module}"), name)

    def __dir__() -> list[str]:
        return sorted(exports)

    return __getattr__, __dir__
