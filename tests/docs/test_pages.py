"""The pages a newcomer reads first: the home page and the gallery show the vehicle and its co-design,
every gallery figure a page shows is made by a gallery script, the gallery's scripts fit the page
(no line cut off), and the user-facing pages hold no history (issue numbers, dated timings: those
belong in docs/development.md)."""

import re

from _markdown import DOCS

GALLERY = DOCS / "gallery"
_FIG = re.compile(r"\]\(([^)\s]*?)([\w.-]+\.png)\)")


def _figures(page):
    return [name for prefix, name in _FIG.findall(page.read_text()) if "figures/" in prefix]


def test_home_page_shows_the_vehicle_and_its_co_design():
    text = (DOCS / "index.md").read_text()
    assert "(guide/vehicle.md)" in text and "(guide/vehicle_design.md)" in text
    images = [p + n for p, n in _FIG.findall(text)]
    assert "gallery/figures/wingbeat.png" in images and "vehicle_pareto.png" in images


def test_gallery_has_vehicle_sections_with_figures():
    text = (GALLERY / "index.md").read_text()
    for title, script in (("## The vehicle", "vehicle.py"), ("## Vehicle co-design", "vehicle_design.py")):
        start = text.index(title + "\n")
        section = text[start:text.find("\n## ", start + 1) if "\n## " in text[start + 1:] else None]
        assert f'--8<-- "docs/gallery/{script}"' in section, title
        assert _FIG.search(section), f"{title}: no figure"


def test_every_gallery_figure_on_a_page_is_made_by_a_gallery_script():
    scripts = "\n".join(p.read_text() for p in GALLERY.glob("*.py"))
    pages = [p for p in DOCS.rglob("*.md")]
    wanted = {name for page in pages for name in _figures(page)}
    assert wanted, "no gallery figures found"
    missing = sorted(name for name in wanted if f'"{name}"' not in scripts)
    assert not missing, f"no gallery script writes {missing}"


def test_gallery_scripts_fit_the_page():
    for script in sorted(GALLERY.glob("*.py")):
        long = [i + 1 for i, line in enumerate(script.read_text().splitlines()) if len(line) > 79]
        assert not long, f"{script.name}: lines {long} are longer than 79 characters (cut off on the page)"


def test_user_pages_hold_no_history():
    history = re.compile(r"\b[Ii]ssue\s+#?\d+|\b20\d\d-\d\d-\d\d\b")
    pages = sorted((DOCS / "guide").glob("*.md")) + [DOCS / "index.md", DOCS / "papers.md", GALLERY / "index.md"]
    found = [(p.name, m.group(0)) for p in pages for m in history.finditer(p.read_text())]
    assert not found, found


def test_vehicle_design_guide_opens_with_its_results_and_ends_with_its_reference():
    text = (DOCS / "guide" / "vehicle_design.md").read_text()
    first = text.split("\n## ")[0]
    assert "1.819 W" in first and "2.848 W" in first  # what it does and its result, first
    assert text.index("<!-- config-reference: vehicle_design") > text.index("## Results")
    assert "| shipped: configs/vehicle_design.toml -->" in text  # the shipped values beside the defaults


def test_config_reference_shows_the_shipped_values_that_differ_from_the_defaults():
    import importlib.util

    import tomllib

    spec = importlib.util.spec_from_file_location("flapjax_docs_hook", DOCS / "_hooks" / "flapjax_docs.py")
    hook = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(hook)
    from flapjax.config import reference_markdown

    table = hook._with_shipped(reference_markdown("vehicle_design", ("design",)), "configs/vehicle_design.toml")
    rows = {}
    for line in table.splitlines()[2:]:
        cells = [c.strip() for c in hook._CELL.split(line)[1:-1]]
        rows[cells[0].strip("`")] = (cells[2], cells[3])
    assert table.splitlines()[0].split("|")[3:5] == [" default ", " `vehicle_design.toml` "]
    shipped = tomllib.loads((DOCS.parent / "configs" / "vehicle_design.toml").read_text())["design"]
    # read independently of the hook: every [design] key the file sets to something else than the default
    for key in ("polish", "check_sensitivities"):
        assert shipped[key] is True and rows[f"design.{key}"] == ("`false`", "**`true`**"), rows[f"design.{key}"]
    assert rows["design.starts"][1] == ""  # the shipped file's value is the default: left blank
