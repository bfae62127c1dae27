"""``dsclab analyze``: the report, the files and a bad option."""

import pytest
from dsclab.verify.cli import main


def test_analyze_command(tmp_path, capsys):
    assert main(["analyze", "--ahat-frozen", "10", "3.6", "0.033", "3.5e-6",
                 "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "every pole has a negative real part" in out
    assert (tmp_path / "filters.png").exists()
    with pytest.raises(SystemExit) as info:
        main(["analyze", "--v-r", "-1"])
    assert info.value.code == 2
