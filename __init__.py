"""dsclab — design, machine-check, simulate and generate C code for the adaptive DSC of Park, Yoo, Park & Choi (2010).

The work is in the sub-packages: :mod:`dsclab.symbolic` (the model and every law, once,
in SymPy), :mod:`dsclab.design` (CasADi Functions, compiled, C code, python-control
systems, scenarios) and :mod:`dsclab.verify` (simulation, studies, report, command line).
Importing ``dsclab`` imports none of them.

Examples
--------
>>> import dsclab
>>> dsclab.__version__ == __import__("importlib.metadata").metadata.version("dsclab")
True
"""

from importlib import metadata as _metadata

__all__ = ["__version__"]

#: The installed distribution's version (``pyproject.toml``).
__version__ = _metadata.version("dsclab")
