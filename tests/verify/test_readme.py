"""README.md's generated blocks: the machinery, and the README against a fresh ``dsclab paper``."""

import json
import shutil
from pathlib import Path

import pytest

from dsclab.design.scenario import Scenario
from dsclab.verify import readme
from dsclab.verify.cli.readme import main as readme_main
from dsclab.verify.paper import run_paper
from dsclab.verify.studies.montecarlo import montecarlo

README = Path(__file__).resolve().parents[2] / "README.md"


def test_replace_blocks_rewrites_only_the_named_bodies():
    text = ("a\n<!-- generated: x -->\nold x\n<!-- end: x -->\nb\n"
            "<!-- generated: y -->\nold y\n<!-- end: y -->\n")
    new = readme.replace_blocks(text, {"x": "new x\nsecond line"})
    assert readme.find_blocks(new) == {"x": "new x\nsecond line", "y": "old y"}
    assert new.startswith("a\n") and "\nb\n" in new


@pytest.mark.parametrize("text, what", [
    ("<!-- generated: x -->\nbody\n", "unbalanced"),
    ("<!-- end: x -->\n", "unbalanced"),
    ("<!-- generated: x -->\n1\n<!-- end: x -->\n<!-- generated: x -->\n2\n<!-- end: x -->\n",
     "twice"),
])
def test_broken_markers_are_one_line_errors(text, what):
    with pytest.raises(readme.ReadmeError, match=what):
        readme.find_blocks(text)


def test_the_readme_has_every_block_once():
    blocks = readme.find_blocks(README.read_text(encoding="utf-8"))
    assert set(readme.BLOCKS) <= set(blocks)


def test_timing_blocks_name_the_machine_and_the_date():
    blocks = readme.find_blocks(README.read_text(encoding="utf-8"))
    for name, block in readme.BLOCKS.items():
        if block.timing:
            assert "measured 20" in blocks[name] and "cores" in blocks[name], name


def test_a_missing_output_file_is_one_line(tmp_path):
    with pytest.raises(readme.ReadmeError, match="complexity.json: not found"):
        readme.render(tmp_path, names=["complexity"])
    with pytest.raises(readme.ReadmeError, match="unknown README block"):
        readme.render(tmp_path, names=["nope"])


@pytest.fixture(scope="module")
def paper_out(tmp_path_factory):
    """A fresh ``dsclab paper`` run of the paper scenario (the README's source)."""
    out = tmp_path_factory.mktemp("paper")
    result = run_paper(Scenario.load("paper"), out)
    return out, result


@pytest.fixture(scope="module")
def montecarlo_out(tmp_path_factory):
    """A fresh ``dsclab montecarlo --n 200 --spread 20%`` of the paper scenario."""
    out = tmp_path_factory.mktemp("montecarlo")
    montecarlo(Scenario.load("paper"), n=200, spread=0.2, out=out)
    return out


@pytest.mark.slow
def test_the_readme_quotes_a_fresh_paper_run(paper_out, montecarlo_out):
    out, _ = paper_out
    stale = readme.stale_blocks(README.read_text(encoding="utf-8"), out,
                                montecarlo=montecarlo_out)
    assert "montecarlo" in readme.render(out, montecarlo=montecarlo_out, timings=False)
    assert not stale, "README blocks differ from a fresh dsclab paper run " \
        "(python -m dsclab.verify.cli.readme --from OUT rewrites them): " + \
        "; ".join(f"{n}: README {old!r} vs fresh {new!r}" for n, (old, new) in stale.items())


@pytest.mark.slow
def test_the_main_job_times_each_step_and_says_where(paper_out):
    out, result = paper_out
    meta = json.loads((out / "paper.json").read_text(encoding="utf-8"))
    assert [s["name"] for s in meta["steps"]] == [n for n, _ in result.steps]
    assert meta["machine"]["cores"] >= 1 and meta["date"][:2] == "20"
    summary = (out / "summary.txt").read_text(encoding="utf-8")
    assert "# time per step" in summary and summary.count(" s ") >= len(meta["steps"])


@pytest.mark.slow
def test_a_changed_number_is_caught_and_rewritten(paper_out, tmp_path, capsys):
    out, _ = paper_out
    changed = tmp_path / "out"
    shutil.copytree(out, changed)
    path = changed / "complexity.json"
    data = json.loads(path.read_text(encoding="utf-8"))
    data["rows"][-1]["output_ops"] += 1000
    path.write_text(json.dumps(data), encoding="utf-8")
    copy = tmp_path / "README.md"
    copy.write_text(README.read_text(encoding="utf-8"), encoding="utf-8")
    assert readme_main(["--from", str(changed), "--readme", str(copy), "--check"]) == 1
    assert "block 'complexity' differs" in capsys.readouterr().out
    assert readme_main(["--from", str(changed), "--readme", str(copy)]) == 0
    assert readme_main(["--from", str(changed), "--readme", str(copy), "--check"]) == 0
    assert readme_main(["--from", str(tmp_path / "none"), "--readme", str(copy),
                        "--check"]) == 2


def _fit_outputs(root, *, undetermined=(), skipped=None):
    fit = root / "fit"
    fit.mkdir(parents=True)
    if skipped:
        (fit / "comparison.json").write_text(json.dumps({"skipped": skipped}))
        return root
    (fit / "comparison.json").write_text(json.dumps({
        "panels": {"u1": {"stated": 2.2, "fitted": 0.4}, "a4hat": {"stated": 320.0,
                                                                   "fitted": 4.0}},
        "stated": {"mean_square_ratio": 51202.4, "within_3x": 1},
        "fitted": {"mean_square_ratio": 8.08, "within_3x": 1}, "reduction": 6337.0,
        "compared": 2, "stated_scenario": "paper", "fitted_scenario": "paper-fitted",
        "label": "inferred by dsclab fit", "figure_time_offset": 0.012,
        "undetermined": list(undetermined)}))
    est = [{"name": "delta1", "label": "δ1", "unit": "", "stated": 1.0, "value": 1.5,
            "half_width_95": 0.25, "determined": True, "at_bound": False}]
    est += [{"name": u, "label": u, "unit": "A", "stated": 0.0, "value": 0.3,
             "half_width_95": None, "determined": False, "at_bound": False}
            for u in undetermined]
    (fit / "inferred.json").write_text(json.dumps({
        "best_hypothesis": {"name": "rk4-1ms", "description": "RK4 at 1 ms"}, "estimates": est}))
    return root


def test_the_fit_block_says_what_the_files_say(tmp_path):
    text = readme.render(_fit_outputs(tmp_path / "a"), names=["fit"])["fit"]
    assert "**reduction 6337×**" in text and "51 202 to 8.08" in text
    assert "| a4hat | 320× | 4× |" in text and "| δ1 | 1 | 1.5 | 1.25 … 1.75 |" in text
    assert "best hypothesis **rk4-1ms** (RK4 at 1 ms)" in text
    assert "1 of 2 panels stated, 1 of 2 fitted" in text
    assert "Every fitted constant is determined" in text
    text = readme.render(_fit_outputs(tmp_path / "b", undetermined=["x3f0_1"]),
                         names=["fit"])["fit"]
    assert "Undetermined by the figures: x3f0_1." in text and "| undetermined |" in text
    assert "did not converge" not in text
    root = _fit_outputs(tmp_path / "d", undetermined=["x2f_1"])
    info = json.loads((root / "fit" / "inferred.json").read_text())
    info["converged"] = False
    info["estimates"][1]["label"] = "x2f(0)[1]"    # named by its label
    (root / "fit" / "inferred.json").write_text(json.dumps(info))
    text = readme.render(root, names=["fit"])["fit"]
    assert "Undetermined by the figures: x2f(0)[1]." in text and "did not converge" in text
    text = readme.render(_fit_outputs(tmp_path / "c", skipped="not the paper's task"),
                         names=["fit"])["fit"]
    assert text == "Not shown: not the paper's task."
    with pytest.raises(readme.ReadmeError, match="comparison.json: not found"):
        readme.render(tmp_path / "none", names=["fit"])
