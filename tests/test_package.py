"""The top-level package: ``dsclab.__version__`` is the installed version, as ``dsclab --version`` prints."""

from importlib import metadata

import dsclab
from dsclab.verify.cli import main


def test_version_is_the_distributions(capsys):
    assert dsclab.__version__ == metadata.version("dsclab")
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"dsclab {dsclab.__version__}"
