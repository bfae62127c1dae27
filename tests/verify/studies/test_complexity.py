"""Remark 3 measured: the complexity table is computed from the chains."""

import json

import pytest
import sympy as sp
from dsclab.symbolic import signals as sg
from dsclab.symbolic.backstepping import BACKSTEPPING_INPUTS, backstepping_chain
from dsclab.symbolic.controller import CONTROLLER_INPUTS, Definition, controller_chain
from dsclab.verify.studies.complexity import complexity, measure_chain


@pytest.fixture(scope="module")
def table():
    return complexity(timing=False)


def test_levels_agree_at_kinematics_and_diverge_after(table):
    """Level 1 is the same design; backstepping's u is > 50x DSC's when expanded."""
    d1, b1 = table.row("dsc", 1), table.row("backstepping", 1)
    assert (d1.output_ops, d1.n_instructions) == (b1.output_ops, b1.n_instructions)
    for lv in (2, 3):
        d, b = table.row("dsc", lv), table.row("backstepping", lv)
        assert b.output_ops > d.output_ops and b.n_instructions > d.n_instructions
    assert table.row("backstepping", 3).output_ops > 50 * table.row("dsc", 3).output_ops
    # DSC grows mildly along the chain; backstepping explodes
    growth_dsc = table.row("dsc", 3).output_ops / table.row("dsc", 1).output_ops
    growth_bs = table.row("backstepping", 3).output_ops / table.row("backstepping", 1).output_ops
    assert growth_bs > 20 * growth_dsc


def test_numbers_are_computed_a_longer_chain_gives_larger_numbers():
    """Insert one extra definition into the DSC chain: every measure of level 3 grows."""
    chain = list(controller_chain())
    i = [d.symbol for d in chain].index(sg.xbar31)
    extra = sp.Symbol("extra", real=True)
    # x̄31 := x̄31' · (1 + sin(S21)²), with x̄31' the original definition
    chain[i] = Definition(extra, chain[i].expr, "test")
    chain.insert(i + 1, Definition(sg.xbar31, extra * (1 + sp.sin(sg.S21) ** 2), "test"))
    base = measure_chain(controller_chain(), 3, controller="dsc", spec=CONTROLLER_INPUTS,
                         timing=False)
    longer = measure_chain(chain, 3, controller="dsc", spec=CONTROLLER_INPUTS, timing=False)
    assert longer.definitions == base.definitions + 1
    for key in ("output_ops", "output_ops_cse", "n_instructions", "c_lines"):
        assert getattr(longer, key) > getattr(base, key), key


def test_backstepping_level_2_is_cheaper_than_level_3():
    spec = {**CONTROLLER_INPUTS, **BACKSTEPPING_INPUTS}
    l2 = measure_chain(backstepping_chain(), 2, controller="backstepping", spec=spec,
                       timing=False)
    l3 = measure_chain(backstepping_chain(), 3, controller="backstepping", spec=spec,
                       timing=False)
    assert l2.output_ops < l3.output_ops and l2.definitions < l3.definitions


def test_compiled_timing_and_files(tmp_path):
    t = complexity(levels=(3,), calls=2000)
    d, b = t.row("dsc", 3), t.row("backstepping", 3)
    assert d.ns_per_call > 0 and b.ns_per_call > d.ns_per_call
    files = t.write(tmp_path)
    assert json.loads(files["complexity.json"].read_text())["rows"][0]["controller"] == "dsc"
    assert "backstepping / DSC at level 3" in files["complexity.txt"].read_text()
    assert files["complexity.png"].stat().st_size > 10_000


def test_bad_level():
    with pytest.raises(ValueError, match="levels"):
        complexity(levels=(4,), timing=False)


def test_plot_labels_every_axis_with_its_unit(table):
    """Each panel names its quantity and unit on y, the design level on x; two colours."""
    fig = table.plot()
    assert len(fig.axes) == 4
    for ax in fig.axes:
        ylabel = ax.get_ylabel()
        assert ylabel and "(" in ylabel and ax.get_xlabel(), ax.get_title(loc="left")
    assert "ns" in fig.axes[3].get_ylabel()
    for ax in fig.axes[:3]:       # timing=False: the time panel says it is not measured
        colours = {ln.get_color() for ln in ax.get_lines()}
        assert len(colours) == 2


def test_sizes_are_cached_by_the_symbolic_source(tmp_path, monkeypatch):
    """A second run reads the sizes (ns/call is measured each time); a damaged file is
    ignored with a warning, an edited symbolic source gives a new key."""
    import shutil

    from dsclab.design.compile import CacheWarning
    from dsclab.verify.studies import complexity as cx
    from dsclab.verify.studies import result_cache
    monkeypatch.setenv("DSCLAB_CACHE_DIR", str(tmp_path / "cache"))
    root = tmp_path / "src"
    for pkg in result_cache.FINGERPRINT_PACKAGES:
        shutil.copytree(result_cache._ROOT / pkg, root / pkg,
                        ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(result_cache, "_ROOT", root)
    first = complexity(timing=False, levels=(1,))
    measured = []
    real = cx.measure_chain
    monkeypatch.setattr(cx, "measure_chain", lambda *a, **k: measured.append(a) or real(*a, **k))
    assert cx.complexity(timing=False, levels=(1,)) == first and measured == []
    path, = (tmp_path / "cache" / "results").glob("complexity-*.json")
    data = json.loads(path.read_text())
    data["payload"]["rows"][0]["output_ops"] = -3
    path.write_text(json.dumps(data))
    with pytest.warns(CacheWarning, match="not a count"):
        assert cx.complexity(timing=False, levels=(1,)) == first
    assert len(measured) == 2
    with open(root / "symbolic" / "controller.py", "a", encoding="utf-8") as fh:
        fh.write("\n# an edit\n")
    cx.complexity(timing=False, levels=(1,))
    assert len(measured) == 4
