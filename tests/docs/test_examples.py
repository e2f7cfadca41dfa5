"""Every Python example of the user guide and the development page runs as written (each in a
fresh namespace, in a temporary folder), and prints what its Output block shows."""

import pytest

from _markdown import EXAMPLE_PAGES, ROOT, examples, same_output

CASES = [(page, i, code, expected) for page in EXAMPLE_PAGES for i, (code, expected) in enumerate(examples(page))]


def test_every_subsystem_page_has_an_example_with_its_output():
    pages = {page.stem: [(c, e) for p, _, c, e in CASES if p == page] for page in EXAMPLE_PAGES}
    for sub in ("actuator", "linkage", "hover", "control", "vehicle", "design", "vehicle_design", "configs"):
        assert pages[sub], f"docs/guide/{sub}.md has no Python example"
        assert all(e is not None for _, e in pages[sub]), f"an example of docs/guide/{sub}.md has no Output block"
    assert any("design.run(" in c for c, _ in pages["vehicle_design"]), "no flapjax.design.run example of the co-design"
    assert any("flapjax.optimize" in c for c, _ in pages["development"]), "no example of the optimisation core"


@pytest.mark.docs
@pytest.mark.parametrize(
    "page, i, code, expected",
    [pytest.param(*case, id=f"{case[0].stem}-{case[1]}",
                  marks=[pytest.mark.slow] if case[2].splitlines()[0].startswith("# slow") else [])
     for case in CASES])
def test_guide_example_runs_and_prints_its_output(page, i, code, expected, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    name = f"{page.relative_to(ROOT)}:python-block-{i}"
    exec(compile(code, name, "exec"), {"__name__": f"docs_example_{page.stem}_{i}"})
    if expected is not None:
        problem = same_output(expected, capsys.readouterr().out)
        assert problem is None, f"{name}: {problem}"


def test_output_comparison_is_to_the_digits_shown():
    assert same_output("rho = 0.2674 (ok)\n", "rho = 0.26741 (ok)") is None
    assert same_output("rho = 0.2674 (ok)", "rho = 0.2690 (ok)") is not None
    assert same_output("rho = 0.2674 (ok)", "rho = 0.2674 (not_converged)") is not None
    assert same_output("77 frequencies", "78 frequencies") is not None
    assert same_output("a\nb", "a") is not None
