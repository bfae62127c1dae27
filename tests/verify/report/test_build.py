"""``dsclab report``: the executed notebook, the HTML page, and the page in a real browser.

The full report is built once per module (about 25 s: the checks, three simulations, the
complexity measurement and the Remark 6 study run inside the notebook).
"""

import copy
import re
import shutil
import sys
from pathlib import Path

import nbformat
import pytest
from dsclab.design.errors import ScenarioError
from dsclab.design.scenario import Scenario
from dsclab.verify.report import build as reporting
from dsclab.verify.report.build import build_report, execute_notebook, notebook_for
from dsclab.verify.report.html_page import external_references as external_refs
from dsclab.verify.report.html_page import render_html
from dsclab.verify.report.notebook import CHECK_MIME
from dsclab.verify.studies.checks import run_checks

REPO = Path(__file__).resolve().parents[3]
CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """The paper's report, built once: (ReportResult, executed notebook, HTML text)."""
    out = tmp_path_factory.mktemp("report")
    result = build_report("paper", out)
    nb = nbformat.read(result.files["ipynb"], as_version=4)
    return result, nb, result.files["html"].read_text(encoding="utf-8")


def _records(nb) -> dict:
    return {o["data"][CHECK_MIME]["id"]: o["data"][CHECK_MIME]
            for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
            if CHECK_MIME in o.get("data", {})}


# --------------------------------------------------------------------------------------
# the executed notebook
# --------------------------------------------------------------------------------------

def test_report_writes_the_notebook_and_the_page(built):
    result, nb, page = built
    assert set(result.files) == {"ipynb", "html"}
    assert [p.name for p in result.files.values()] == ["derivation.ipynb", "derivation.html"]
    nbformat.validate(nb)
    assert page.startswith("<!DOCTYPE html>") and len(page) > 100_000
    assert result.execute_seconds <= result.seconds
    print(f"\nreport built in {result.seconds:.1f} s (execution {result.execute_seconds:.1f} s)")


def test_every_cell_ran_on_a_fresh_kernel_without_error(built):
    _, nb, _ = built
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert len(code) > 20
    assert [c.execution_count for c in code] == list(range(1, len(code) + 1))
    outputs = [o for c in code for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    assert not [o for o in outputs if o.get("name") == "stderr" and "Traceback" in o.text]


def test_the_scenario_is_injected_after_the_parameters_cell(built):
    _, nb, _ = built
    tags = [c.metadata.get("tags", []) for c in nb.cells]
    i = tags.index(["parameters"])
    assert tags[i + 1] == ["injected-parameters"]
    assert nb.cells[i + 1].source == "SCENARIO = 'paper'\nSTUDY_DIR = 'outputs'"
    assert nb.metadata["dsclab"]["scenario"] == "paper"


def test_every_check_appears_with_the_verdict_of_dsclab_check(built):
    result, nb, page = built
    report = run_checks()
    expected = {r.id: r.verdict.value for r in report.results}
    shown = {cid: rec["verdict"] for cid, rec in _records(nb).items()}
    assert shown == expected
    assert result.verdicts == expected
    for cid, verdict in expected.items():
        assert f'id="check-{cid}" data-check="{cid}" data-verdict="{verdict}"' in page, cid


def test_section_iv_parts_appear_and_missing_features_get_one_sentence(built):
    _, nb, page = built
    alts = re.findall(r'<img src="data:image/png;base64,[^"]+" alt="([^"]+)"', page)
    assert any(a.startswith("Fig. 2") for a in alts) and any(a.startswith("Fig. 3") for a in alts)
    assert any(a.startswith("Remark 3") for a in alts) and any(a.startswith("Remark 6") for a in alts)
    assert "backstepping / DSC at level 3" in page            # the complexity table
    assert "tracking errors after t = 20 s" in page           # DSC vs backstepping
    notes = [o.data["text/markdown"] for c in nb.cells if c.cell_type == "code"
             for o in c.outputs if "text/markdown" in o.get("data", {})]
    sens = [n for n in notes if n.startswith("Sensitivity studies")]
    import importlib.util
    if importlib.util.find_spec("dsclab.verify.studies.sensitivity") is not None:
        # the feature exists: its summary is shown, the placeholder sentence is not
        assert "normalized sensitivities d ln J / d ln p" in page and sens == []
    else:
        assert len(sens) == 1 and sens[0].count(". ") == 0 and sens[0].endswith(".")


def test_a_report_without_main_job_outputs_names_the_missing_figures_in_one_line(built):
    result, nb, page = built
    notes = [o.data["text/markdown"] for c in nb.cells if c.cell_type == "code"
             for o in c.outputs if "text/markdown" in o.get("data", {})
             and o.data["text/markdown"].startswith("Study figures not included")]
    assert len(notes) == 1 and "\n" not in notes[0] and "`dsclab paper --out DIR`" in notes[0]
    assert result.figures == () and "remark5.png" in result.missing
    assert "study figures not included: remark5.png" in result.report()
    assert page.count("Study figures not included") == 1


def test_the_page_shows_conditions_as_mathml(built):
    _, _, page = built
    for cid in ("eq14-h2", "eq35", "eq18"):
        card = re.search(rf'<div class="check" id="check-{cid}".*?</dl></div>', page,
                         re.S).group(0)
        cond = re.search(r"<dt>condition</dt><dd>(.*?)</dd>", card, re.S).group(1)
        assert "<math" in cond and "**" not in card, cid


def test_the_page_flags_panels_far_from_the_paper(built):
    from dsclab.verify import simulate
    from dsclab.verify.studies.paper_data import compare
    _, _, page = built
    cmp = compare(simulate(Scenario.load("paper").with_controller(kind="dsc")))
    notes = re.findall(r"<strong>Flagged, the DSC run:</strong>(.*?)</p>", page, re.S)
    if cmp.flagged():
        assert len(notes) == 1
        assert all(f" {r.panel} " in notes[0] for r in cmp.flagged())
        assert all(f" {r.panel} " not in notes[0] for r in cmp.rows if not r.flagged)
    else:
        assert notes == []


def test_the_kernel_is_this_interpreter():
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(
        "import sys, os; print(sys.executable); print(os.environ['IPYTHONDIR'])")])
    execute_notebook(nb)
    exe, ipdir = nb.cells[0].outputs[0].text.split()
    assert Path(exe).resolve() == Path(sys.executable).resolve()
    assert "dsclab-kernel-" in ipdir                # a fresh IPython directory


# --------------------------------------------------------------------------------------
# the HTML page
# --------------------------------------------------------------------------------------

def test_the_page_references_no_external_resource(built):
    _, _, page = built
    assert external_refs(page) == []
    assert "<script" not in page
    srcs = re.findall(r'<img src="([^"]{0,30})', page)
    assert srcs and all(s.startswith("data:image/") for s in srcs)


def test_the_page_has_an_anchor_and_a_toc_link_per_equation_number(built):
    _, _, page = built
    nav = re.search(r'<nav id="toc".*?</nav>', page, re.S).group(0)
    for n in range(1, 40):
        assert f'id="eq{n}"' in page, n
        assert f'href="#eq{n}"' in nav, n
    assert nav.count('href="#sec-') >= 25


def test_the_page_shows_derived_expressions_as_mathml(built):
    _, nb, page = built
    latex_outputs = sum("text/latex" in o.get("data", {}) for c in nb.cells
                        if c.cell_type == "code" for o in c.outputs)
    assert latex_outputs >= 40
    assert page.count('<div class="output derived">') == latex_outputs
    assert page.count("<math ") > 200


def test_a_changed_verdict_changes_the_page(built):
    _, nb, page = built
    mutated = copy.deepcopy(nb)
    for cell in mutated.cells:
        for o in cell.get("outputs", []):
            rec = o.get("data", {}).get(CHECK_MIME)
            if rec and rec["id"] == "eq36":
                rec["verdict"] = "refuted"
                rec["counterexample"] = {"S11": 0.5}
    after = render_html(mutated)
    assert 'id="check-eq36" data-check="eq36" data-verdict="holds"' in page
    assert 'id="check-eq36" data-check="eq36" data-verdict="refuted"' in after
    assert "S11 = 0.5" in after and "differ from their records" in after
    table = re.search(r'<div id="all-checks-table">.*?</table>', after, re.S).group(0)
    assert re.search(r'<tr class="v-refuted" data-verdict="refuted"[^>]*><td><code>'
                     r'<a href="#check-eq36">', table)


# --------------------------------------------------------------------------------------
# in a real browser
# --------------------------------------------------------------------------------------

_MEASURE = r"""
const maths = [...document.querySelectorAll('math')];
const empty = maths.filter(m => { const r = m.getBoundingClientRect();
                                  return !(r.width > 0 && r.height > 0); }).length;
const main = document.querySelector('main').cloneNode(true);
main.querySelectorAll('pre').forEach(p => p.remove());
const imgs = [...document.images];
return {maths: maths.length, empty: empty,
        display: getComputedStyle(maths[0]).display,
        mfracHeight: document.querySelector('math[display="block"] mfrac')
                             .getBoundingClientRect().height,
        lineHeight: parseFloat(getComputedStyle(document.querySelector('main p')).lineHeight),
        text: main.textContent,
        images: imgs.length,
        broken: imgs.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.alt),
        navPosition: getComputedStyle(document.querySelector('nav')).position};
"""


@pytest.fixture(scope="module")
def browser():
    if not (CHROMIUM.exists() and CHROMEDRIVER.exists()):
        pytest.skip("Chromium is not installed here (Debian: apt-get install chromium "
                    "chromium-driver gives /usr/bin/chromium and /usr/bin/chromedriver)")
    webdriver = pytest.importorskip("selenium.webdriver",
                                    reason="selenium is not installed (pip install selenium)")
    import tempfile

    from selenium.webdriver.chrome.service import Service
    profile = tempfile.mkdtemp(prefix="dsclab-chromium-")
    opts = webdriver.ChromeOptions()
    opts.binary_location = str(CHROMIUM)
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--hide-scrollbars",
                 f"--user-data-dir={profile}", "--window-size=1366,768"):
        opts.add_argument(flag)
    driver = webdriver.Chrome(service=Service(executable_path=str(CHROMEDRIVER)), options=opts)
    driver.execute_cdp_cmd("Emulation.setDeviceMetricsOverride",
                           {"width": 1366, "height": 768, "deviceScaleFactor": 1,
                            "mobile": False})
    yield driver
    driver.quit()
    shutil.rmtree(profile, ignore_errors=True)


def test_the_page_renders_in_chromium(built, browser, tmp_path):
    result, _, page = built
    browser.get(result.files["html"].as_uri())
    m = browser.execute_script(_MEASURE)
    # MathML is laid out as math, every formula has a size, fractions stack
    assert "math" in m["display"], m["display"]
    assert m["maths"] == page.count("<math ") and m["empty"] == 0
    assert m["mfracHeight"] > m["lineHeight"]
    # no formula is left as LaTeX source in the text a reader sees (code excluded)
    raw = re.findall(r"\\(?:frac|begin|end|dot|hat|bar|tilde|left|right|sum|int|tag|mathrm|"
                     r"alpha|gamma|sigma|theta|omega|tau|delta|zeta|Phi|Xi)\b|\$\$", m["text"])
    assert raw == []
    # every figure loaded
    assert m["images"] >= 4 and m["broken"] == []
    assert m["navPosition"] == "sticky"
    shot = tmp_path / "report.png"
    browser.execute_script("window.scrollTo(0, 0)")
    assert browser.save_screenshot(str(shot)) and shot.stat().st_size > 10_000
    artifacts = REPO / "out" / "test-artifacts"
    try:
        artifacts.mkdir(parents=True, exist_ok=True)
        shutil.copy(shot, artifacts / "report.png")
    except OSError:
        pass  # a read-only checkout: the screenshot stays under pytest's tmp_path


def test_the_page_prints(built, browser):
    result, _, _ = built
    browser.get(result.files["html"].as_uri())
    browser.execute_cdp_cmd("Emulation.setEmulatedMedia", {"media": "print"})
    try:
        assert browser.execute_script(
            "return getComputedStyle(document.querySelector('nav')).position") == "static"
        pdf = browser.execute_cdp_cmd("Page.printToPDF", {"printBackground": True})["data"]
    finally:
        browser.execute_cdp_cmd("Emulation.setEmulatedMedia", {"media": ""})
    import base64
    data = base64.b64decode(pdf)
    assert data[:5] == b"%PDF-" and data.count(b"/Type /Page") > 10


# --------------------------------------------------------------------------------------
# options, errors, command line, main job
# --------------------------------------------------------------------------------------

@pytest.mark.slow
def test_the_main_job_figures_are_embedded_once_each_in_their_section(tmp_path):
    """A directory holding (fake, tiny) outputs of ``dsclab paper``: each figure once."""
    import importlib.util
    spec = importlib.util.spec_from_file_location(
        "study_figures_helpers", Path(__file__).with_name("test_html_study_figures.py"))
    helpers = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(helpers)
    NAMES, write_outputs = helpers.NAMES, helpers.write_outputs
    data = write_outputs(tmp_path, NAMES + ["extra.png"])
    (tmp_path / "remark5.txt").write_text("# Remark 5 checked by simulation: marker-r5\n")
    (tmp_path / "analysis.txt").write_text("Linearization marker-an\n")
    result = build_report("paper", tmp_path)
    page = result.files["html"].read_text(encoding="utf-8")
    for name, b64 in data.items():
        assert page.count(b64) == 1, name
    assert set(result.figures) == set(data) and result.missing == ()
    assert "Study figures not included" not in page and external_refs(page) == []
    # in their sections: Fig. 2 before Remark 3's table, Remark 5's figure after its heading
    at = {n: page.index(b64) for n, b64 in data.items()}
    heading = {h: page.index(f'id="sec-{h}') for h in
               ("remark-3-measured", "remark-5-by-simulation", "the-linearization",
                "sensitivity-the-gain-sweep", "other-figures-of-this-run")}
    assert at["fig2.png"] < at["fig3.png"] < heading["remark-3-measured"] < at["complexity.png"]
    assert heading["remark-5-by-simulation"] < page.index("marker-r5") < at["remark5.png"]
    assert heading["the-linearization"] < page.index("marker-an") < at["filters.png"]
    assert heading["sensitivity-the-gain-sweep"] < at["sweep/plots/oat_overview.png"]
    assert at["tornado.png"] < heading["other-figures-of-this-run"] < at["extra.png"]


def test_a_bad_scenario_fails_before_anything_runs(tmp_path):
    with pytest.raises(ScenarioError):
        build_report(tmp_path / "missing.toml", tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_scenario_arguments_become_string_literals(tmp_path):
    assert reporting._scenario_arg("paper-noise-free", tmp_path) == ("paper-noise-free",
                                                                      "paper-noise-free")
    path = tmp_path / "mine.toml"
    base = Scenario.load("paper")
    base.replace(name="mine", gains=base.gains.replace(k2=5.0)).to_toml(path)
    arg, name = reporting._scenario_arg(path, tmp_path)
    assert (arg, name) == (str(path.resolve()), "mine")
    arg, name = reporting._scenario_arg(Scenario.load(path), tmp_path)
    assert Path(arg).parent == tmp_path and Scenario.load(arg).gains.k2 == 5.0
    assert reporting._scenario_arg(base, tmp_path) == ("paper", "paper")
    tricky = "x'); import os; ('"
    cell = next(c for c in notebook_for(tricky).cells
                if "injected-parameters" in c.metadata.get("tags", []))
    assert cell.source == f"SCENARIO = {tricky!r}"
    import ast
    assert ast.literal_eval(cell.source.split("=", 1)[1].strip()) == tricky


def test_precomputed_runs_and_checks_reach_the_notebook_as_literals(tmp_path):
    """The main job's traces and check results are handed over as files of the kernel's
    directory, named by string literals only; an unknown run key is refused."""
    import json as _json

    import numpy as np
    from dsclab.symbolic.checking import CheckResult, Verdict
    from dsclab.verify.report import build as reporting
    from dsclab.verify.sim.trace import Trace
    tr = Trace.empty(3)
    tr.t[:] = np.arange(3.0)
    res = CheckResult("eq6", "c", "m", Verdict.HOLDS, Verdict.HOLDS, "e", differences=())
    records, names = reporting._precomputed(tmp_path, {"dsc": tr}, [res])
    assert names == {"dsc": "trace-dsc.npz"} and records == "check-records.json"
    np.testing.assert_array_equal(Trace.load(tmp_path / names["dsc"]).t, tr.t)
    assert _json.loads((tmp_path / records).read_text())[0]["id"] == "eq6"
    nb = reporting.notebook_for("paper", check_records=records, traces=names)
    cell = next(c for c in nb.cells if "injected-parameters" in c.metadata.get("tags", []))
    assert cell.source.splitlines()[1:] == ["CHECK_RECORDS = 'check-records.json'",
                                            "TRACES = {'dsc': 'trace-dsc.npz'}"]
    with pytest.raises(reporting.ReportError, match="traces"):
        reporting._precomputed(tmp_path, {"noise": tr}, None)
