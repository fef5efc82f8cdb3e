"""Every ```python block of README.md runs as written (issue 11: documentation that runs).

The blocks run in order, in one namespace, in a fresh directory: a later block may use an
earlier one's names, as a reader following the README would. The analysis block reads
``run/results.parquet``, which the README's ``pfc evaluate ... --out run/`` writes; here a
two-grasp run on the built-in mug over 27 poses. A block whose first line says it needs a
Ray cluster is only compiled.
"""

import re
from pathlib import Path

import pytest
from pfc_rs.cli import main

README = Path(__file__).resolve().parent.parent / "README.md"
BLOCKS = re.findall(r"^```python\n(.*?)^```", README.read_text(), flags=re.S | re.M)


def test_readme_has_python_blocks():
    assert len(BLOCKS) >= 6
    assert not any(re.search(r"\[\.\.\.\]|\.\.\.\)|, \.\.\.\]", b) for b in BLOCKS), "placeholders in a README block"


@pytest.fixture(scope="module")
def readme_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("readme")
    assert main(["plan", "mug", "--out", str(d / "db.parquet"), "-k", "2", "-q"]) == 0
    assert (
        main(["evaluate", str(d / "db.parquet"), "--out", str(d / "run"), "--grid", "10", "10", "20", "20", "-q"]) == 0
    )
    return d


def test_readme_python_blocks_run(readme_dir, monkeypatch):
    monkeypatch.chdir(readme_dir)
    ns: dict = {"__name__": "readme"}
    ran = 0
    for i, block in enumerate(BLOCKS):
        code = compile(block, f"README.md python block {i + 1}", "exec")
        if block.lstrip().startswith("# needs a Ray cluster"):
            continue
        exec(code, ns)
        ran += 1
    assert ran == len(BLOCKS) - 1
    # What the blocks claim, checked on what they produced.
    assert (readme_dir / "fig4.png").stat().st_size > 0 and (readme_dir / "mug.parquet").exists()
    assert ns["summary"]["p_fc"].is_between(0, 1).all() and ns["poses"].height == 125
    from pfc_rs.grid import STATUS_NAMES

    assert ns["r"].status in STATUS_NAMES and ns["q"].epsilon == ns["pfc_rs"].epsilon(ns["w"])
    assert ns["db"][0].metadata["object_fingerprint"]["sha256"]
