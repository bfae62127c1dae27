"""``dsclab complexity``: the table, JSON and files."""

import json

from dsclab.verify.cli import main


def test_complexity_command(tmp_path, capsys):
    assert main(["complexity", "--no-timing", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "backstepping / DSC at level 3" in out and (tmp_path / "complexity.png").exists()
    assert main(["complexity", "--no-timing", "--format", "json"]) == 0
    assert json.loads(capsys.readouterr().out)["rows"][0]["level"] == 1
