"""The documentation: generated tables equal what docs/results/ gives, the README stays a
short user's page, every relative link resolves, and no tracked file tells the history of
the work instead of what is."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

from bench.cli import main
from bench.docs import BLOCK, pages

ROOT = Path(__file__).parent.parent
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
HISTORY = re.compile(r"\bissues?\s+#?\d+|[(]issue\b|\b(this|last)\s+session\b", re.I)


def _copy_docs(tmp_path: Path) -> Path:
    shutil.copy(ROOT / "README.md", tmp_path / "README.md")
    shutil.copytree(ROOT / "docs", tmp_path / "docs")
    return tmp_path


@pytest.mark.slow
def test_committed_docs_are_what_the_generator_gives(capsys):
    assert main(["docs", "--check", "--root", str(ROOT)]) == 0, capsys.readouterr().out


def test_a_number_edited_by_hand_in_a_generated_block_is_stale(tmp_path, capsys):
    root = _copy_docs(tmp_path)
    page = root / "docs" / "evaluation.md"
    text = page.read_text()
    m = next(m for m in BLOCK.finditer(text) if re.search(r"\d", m.group(3)))
    body = re.sub(r"\d", lambda d: str((int(d.group(0)) + 1) % 10), m.group(3), count=1)
    page.write_text(text[:m.start(3)] + body + text[m.end(3):])
    capsys.readouterr()
    assert main(["docs", "--check", "--root", str(root)]) == 1
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1 and out[0].startswith("docs/evaluation.md:")
    assert page.read_text() != text                  # --check wrote nothing back
    assert main(["docs", "--root", str(root)]) == 0  # regenerating repairs it
    assert page.read_text() == text


def test_the_expected_generated_blocks_exist():
    names = {p.relative_to(ROOT).as_posix(): [m.group(2) for m in BLOCK.finditer(p.read_text())]
             for p in pages(ROOT)}
    assert "headline" in names["README.md"]
    assert {"evaluation-system1", "evaluation-system2", "evaluation-system3"} <= set(
        names["docs/evaluation.md"])
    assert {"benchmarks", "complexity"} <= set(names["docs/benchmarks.md"])
    for n in (1, 2, 3):
        assert f"evaluation-system{n}" in names[f"docs/system{n}.md"]
    assert {"robustness-paired", "robustness-rates", "robustness-delays"} <= set(
        names["docs/robustness.md"])
    assert {"road-compare", "road-faults"} <= set(names["docs/road.md"])
    assert "road-headline" in names["README.md"]


def _row(study, robust, index=None, fault=None, false_alarm=False, wrong=(), isolated=None,
         seed=1):
    return {"study": study, "system": 1, "robust": robust, "fault": fault, "seed": seed,
            "fault_time_s": 10.0 if fault else None, "false_alarm": false_alarm,
            "wrong_dtcs": list(wrong), "isolation_time_s": isolated,
            "draw": {} if index is None else {"index": index}}


def test_the_paired_table_compares_only_the_runs_both_diagnoses_made():
    from bench.docs import paired
    rows = [_row("envelope_robust", True, 0), _row("envelope_nominal", False, 0, false_alarm=True,
                                                   wrong=["f_pe"]),
            _row("envelope_robust", True, 1, fault="f_pe", isolated=12.0),
            _row("envelope_nominal", False, 1, fault="f_pe"),
            _row("envelope_robust", True, 2, false_alarm=True),         # no nominal twin
            _row("delays_robust", True, fault="f_pe", isolated=13.0, seed=4),
            _row("delays_nominal", False, fault="f_pe", isolated=10.5, seed=4),
            _row("delays_nominal", False, fault="f_pe", isolated=10.5, seed=5)]
    lines = paired(rows).splitlines()
    assert ("| envelope draws | 1 | 2 | 0/1 (≤ 95.0 %) → 1/1 (≤ 100.0 %) | 0/2 (≤ 77.6 %) → "
            "1/2 (≤ 97.5 %) | 1/1 → 0/1 | 2 s → never |") in lines
    assert any(ln.startswith("| FTP75, nominal plant, a fault at a random time | 1 | 1 | – | "
                             "0/1 (≤ 95.0 %) → 0/1 (≤ 95.0 %) | 1/1 → 1/1 | 3 s → 0.5 s |")
               for ln in lines), lines


def test_the_road_tables_set_the_three_configurations_side_by_side():
    from bench.docs import road_compare, road_faults, road_headline
    rows = [{**_row("wide_nominal", False, 0, false_alarm=True, wrong=["f_em_ki"]), "system": 2},
            {**_row("wide_robust", True, 0), "system": 2},
            {**_row("wide_road", True, 0), "system": 2, "road": True},
            {**_row("wide_nominal", False, 1, fault="f_pe"), "system": 2},
            {**_row("wide_robust", True, 1, fault="f_pe", isolated=40.0), "system": 2},
            {**_row("wide_road", True, 1, fault="f_pe", isolated=12.0), "system": 2, "road": True},
            {**_row("wide_road", True, 2, fault="f_a_x_sens", isolated=15.0), "system": 2,
             "road": True}]
    lines = road_compare(rows).splitlines()
    assert ("| wide envelope draws | 2 | nominal | 2 | 1/1 (≤ 100.0 %) | 1/2 (≤ 97.5 %) | 0/1 "
            "| never / never |") in lines
    assert ("| wide envelope draws | 2 | road | 3 | 0/1 (≤ 95.0 %) | 0/3 (≤ 63.2 %) | 2/2 "
            "| 2 s / 5 s |") in lines
    faults = road_faults(rows).splitlines()
    assert "| wide envelope draws | 2 | f_a_x_sens | – | – | 1/1 (100 %), 5 s |" in faults
    assert ("| wide envelope draws | 2 | f_pe | 0/1 (0 %), never | 1/1 (100 %), 30 s | "
            "1/1 (100 %), 2 s |") in faults
    head = road_headline(rows).splitlines()
    assert any(ln.startswith("| 2 | 1/1 (≤ 100.0 %) → 0/1 (≤ 95.0 %) → 0/1 (≤ 95.0 %) |")
               for ln in head), head


def test_readme_is_short_and_its_quick_start_is_make_demo_and_make_test():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 250
    section = text.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    block = re.search(r"\n\n((?:    \S.*\n)+)", section).group(1)
    assert [ln.strip() for ln in block.splitlines()] == ["make demo", "make test"]


@pytest.mark.parametrize("page", pages(ROOT), ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_relative_link_points_to_an_existing_file(page):
    for target in LINK.findall(page.read_text()):
        if re.match(r"[a-z]+:", target) or target.startswith("#"):
            continue
        path = (page.parent / target.split("#", 1)[0]).resolve()
        assert path.exists(), f"{page.name}: link {target} has no file"


def _tracked_text_files() -> list[Path]:
    out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True)
    files = {ROOT / name for name in out.stdout.decode().split("\0") if name}
    files |= set(pages(ROOT))                        # the docs, tracked or about to be
    return sorted(p for p in files if p.is_file() and b"\0" not in p.read_bytes()[:8192])


@pytest.mark.slow
def test_no_file_speaks_of_issue_numbers_or_sessions():
    found = []
    for path in _tracked_text_files():
        try:
            text = path.read_text()
        except UnicodeDecodeError:
            continue
        for i, line in enumerate(text.splitlines(), 1):
            if HISTORY.search(line):
                found.append(f"{path.relative_to(ROOT)}:{i}: {line.strip()}")
    assert not found, "\n".join(found)


CITED = re.compile(r"(?<![\w/.-])((?:\.\./|/)?[\w/.-]*[\w-]\.(?:md|txt))\b")
OUTPUTS = ("out/", "/tmp/", "runs/", "report.md", "/report.md", "trace.txt", "ecu.txt")
# ^ what the commands write, not documents to read

@pytest.mark.slow
def test_every_document_a_file_cites_is_in_the_repository():
    """A reader who clones the repository can open every document a file cites, by its
    path from the root or from the file, or by its name; nothing points outside it."""
    files = _tracked_text_files()
    names = {p.name for p in files}
    missing = []
    for path in files:
        try:
            text = path.read_text()
        except UnicodeDecodeError:
            continue
        for i, line in enumerate(text.splitlines(), 1):
            for cited in CITED.findall(line):
                if cited.startswith(OUTPUTS):
                    continue
                here = [ROOT / cited.lstrip("/"), path.parent / cited]
                found = cited in names if "/" not in cited else any(p.exists() for p in here)
                if cited.startswith("/") or not found:
                    missing.append(f"{path.relative_to(ROOT)}:{i}: {cited}")
    assert not missing, "\n".join(missing)
