"""Generated C sources: contents, determinism, no heap, documented headers, safe writing."""

import re
import subprocess
import sys

import pytest

from dsclab.design import Scenario
from dsclab.design.codegen import FileExistsInOutput, operation_count, render, write

HEAP = re.compile(r"\b(malloc|calloc|realloc|free)\s*\(")


def heap_calls(text: str) -> list[str]:
    """Heap-allocation calls in C source text."""
    return HEAP.findall(text)


@pytest.fixture(scope="module")
def full():
    return render(Scenario.paper(), harness=True)


def test_files_of_each_option_set(full):
    assert set(full.files) == {"dsc_controller.c", "dsc_controller.h", "plant_rhs.c",
                               "plant_rhs.h", "dsc_reference.c", "dsc_reference.h",
                               "closed_loop.c", "Makefile", "CMakeLists.txt"}
    only = render(Scenario.paper())
    assert set(only.files) == {"dsc_controller.c", "dsc_controller.h", "Makefile",
                               "CMakeLists.txt"}
    assert "plant_rhs.c" in render(Scenario.paper(), with_plant=True).files


@pytest.mark.parametrize("opts", [dict(harness=True), dict(gains="runtime", real="float",
                                                           discretization="euler", harness=True)])
def test_no_heap_allocation_in_generated_sources(opts):
    """The generated C never calls malloc/calloc/realloc/free."""
    g = render(Scenario.paper(), **opts)
    for name, text in g.files.items():
        assert heap_calls(text) == [], name


def test_heap_detector_finds_a_malloc():
    """The detector of the previous test is not blind."""
    assert heap_calls("double *w = malloc(8 * n); free (w);") == ["malloc", "free"]
    assert heap_calls("casadi_free_mem(x);") == []


def test_same_options_give_byte_identical_files_across_processes(full):
    """Determinism: a fresh interpreter renders the same bytes (same hash)."""
    code = ("from dsclab.design.codegen import render; from dsclab.design import Scenario; "
            "print(render(Scenario.paper(), harness=True).sha256)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == full.sha256


def test_hash_changes_with_any_option_or_gain(full):
    s = Scenario.paper()
    hashes = {full.sha256,
              render(s, harness=True, discretization="euler").sha256,
              render(s, harness=True, real="float").sha256,
              render(s, harness=True, gains="runtime").sha256,
              render(s.replace(gains=s.gains.replace(k1=s.gains.k1 * (1 + 1e-12))),
                     harness=True).sha256}
    assert len(hashes) == 5


def test_header_documents_inputs_outputs_units_and_work_sizes(full):
    h = full.files["dsc_controller.h"]
    for needle in ("x1", "[rad/s]", "[A]", "[V]", "dsc_controller_step_SZ_W", "rk4",
                   "NULL pointer skips", "k1 = 3.0", "dsc_controller_step_work"):
        assert needle in h, needle
    runtime = render(Scenario.paper(), gains="runtime").files["dsc_controller.h"]
    assert "gains    [17] gains, in this order: k1, k2, k3" in runtime
    assert "h        [1] sample period [s]" in runtime
    assert "#ifndef DSC_CONTROLLER_H" in h


def test_no_machine_paths_or_dates_in_generated_files(full):
    for name, text in full.files.items():
        assert "/tmp" not in text and "/home" not in text, name
        assert not re.search(r"\b20\d\d-\d\d-\d\d\b", text), name


def test_write_refuses_to_overwrite_without_force(tmp_path, full):
    out = tmp_path / "new" / "dir"
    paths = write(full, out)
    assert (out / "MANIFEST.sha256").read_text() == full.manifest
    assert set(paths) == set(full.files) | {"MANIFEST.sha256"}
    (out / "dsc_controller.c").write_text("edited")
    with pytest.raises(FileExistsInOutput, match="--force"):
        write(full, out)
    assert (out / "dsc_controller.c").read_text() == "edited"
    write(full, out, force=True)
    assert (out / "dsc_controller.c").read_text() == full.files["dsc_controller.c"]


def test_operation_count_counts_arithmetic_only():
    import casadi as ca
    x = ca.SX.sym("x", 2)
    f = ca.Function("f", [x], [ca.sqrt(x[0] * x[1]) + 2.0])
    c = operation_count(f)
    assert (c["flops"], c["transcendental"]) == (3, 1)


@pytest.mark.parametrize("kwargs, needle", [
    ({"gains": "static"}, "gains"), ({"real": "half"}, "real"),
    ({"discretization": "bdf"}, "discretization")])
def test_bad_render_options_name_the_argument(kwargs, needle):
    with pytest.raises(ValueError, match=needle):
        render(Scenario.paper(), **kwargs)
