"""scripts/results.py: one command regenerates the results page from whichever benches exist."""

import importlib.util
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def results():
    spec = importlib.util.spec_from_file_location("results", ROOT / "scripts" / "results.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["results"] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


@pytest.fixture
def bench_dir(tmp_path):
    bench = tmp_path / "bench"
    bench.mkdir()
    (bench / "fake_table.py").write_text(
        textwrap.dedent("""
        import sys
        quick = "--quick" in sys.argv
        print("# fake bench")
        print("mode:", "quick" if quick else "full")
        print("| column | value |")
        print("|---|---|")
        print("| speed | 42 |")
    """)
    )
    (bench / "broken.py").write_text("import sys\nprint('half way')\nsys.exit('it broke')\n")
    return bench


def test_page_has_a_section_per_bench_with_anchor_machine_date(results, bench_dir, tmp_path):
    page = tmp_path / "RESULTS.md"
    code = results.main(["--bench-dir", str(bench_dir), "--out", str(page), "--quick"])
    assert code == 1  # the broken bench fails the run, but the page is written
    text = page.read_text()
    assert '<a id="bench-fake-table"></a>' in text and '<a id="bench-broken"></a>' in text
    assert "| speed | 42 |" in text  # its table stays a Markdown table
    assert "mode: quick" in text  # --quick reached the bench (its source mentions the flag)
    assert text.count("machine: ") == 2 and text.count("date: ") == 2
    assert "it broke" in text and "failed (exit 1)" in text
    assert "[#bench-fake-table](#bench-fake-table)" in text  # the table of contents


def test_only_reruns_one_bench_and_keeps_the_other_sections(results, bench_dir, tmp_path):
    page = tmp_path / "RESULTS.md"
    results.main(["--bench-dir", str(bench_dir), "--out", str(page)])
    (bench_dir / "broken.py").write_text("print('fixed now')\n")
    assert (
        results.main(["--bench-dir", str(bench_dir), "--out", str(page), "--only", "fake-table"])
        == 0
    )
    text = page.read_text()
    assert "it broke" in text and "fixed now" not in text  # kept from the previous page
    assert "failed (exit 1), full run of" in text  # the kept section's status in the contents
    assert (
        results.main(["--bench-dir", str(bench_dir), "--out", str(page), "--skip", "fake-table"])
        == 0
    )
    assert "fixed now" in page.read_text()


def test_unknown_names_are_refused(results, bench_dir, tmp_path):
    with pytest.raises(SystemExit):
        results.main(
            ["--bench-dir", str(bench_dir), "--out", str(tmp_path / "R.md"), "--only", "nope"]
        )


def test_the_real_benches_are_found_in_page_order(results, capsys):
    assert results.main(["--list"]) == 0
    names = [line.split()[0] for line in capsys.readouterr().out.splitlines()]
    assert names[0] == "env" and "baselines" in names


def test_the_page_names_no_folder_of_the_machine(results, bench_dir, tmp_path):
    (bench_dir / "paths.py").write_text(
        "import os\nprint('files in', os.path.join(os.getcwd(), 'out', 'x'))\n"
        "print('home', os.path.expanduser('~/data'))\n")
    page = tmp_path / "RESULTS.md"
    results.main(["--bench-dir", str(bench_dir), "--out", str(page), "--only", "paths"])
    text = page.read_text()
    assert "files in out/x" in text and "home ~/data" in text
    assert str(ROOT) not in text and str(Path.home()) + "/" not in text


def test_recorded_takes_a_section_from_an_earlier_runs_saved_output(results, bench_dir, tmp_path):
    page = tmp_path / "RESULTS.md"
    saved = tmp_path / "saved.txt"
    saved.write_text("# fake bench\n| column | value |\n|---|---|\n| speed | 7 |\n")
    argv = ["--bench-dir", str(bench_dir), "--out", str(page), "--only", "fake-table"]
    assert results.main([*argv, "--recorded", "fake-table", str(saved), "--seeds 1"]) == 0
    text = page.read_text()
    assert "| speed | 7 |" in text and "| speed | 42 |" not in text  # not run again
    assert "`python bench/fake_table.py --seeds 1` · full run · recorded" in text
    assert "| Fake table | [#bench-fake-table](#bench-fake-table) | recorded run |" in text
    assert results.main([*argv[:4], "--only", "broken"]) == 1  # another bench rerun: kept
    assert "| recorded run of " in page.read_text() and "| speed | 7 |" in page.read_text()


def test_recorded_twice_for_one_bench_shows_both_runs_in_order(results, bench_dir, tmp_path):
    page = tmp_path / "RESULTS.md"
    first, second = tmp_path / "first.txt", tmp_path / "second.txt"
    first.write_text("sampling: ratio 1.02\n")
    second.write_text("learning: ratio 0.98\n")
    argv = ["--bench-dir", str(bench_dir), "--out", str(page), "--only", "fake-table"]
    assert results.main([*argv, "--recorded", "fake-table", str(first), "--part a",
                         "--recorded", "fake-table", str(second), "--part b"]) == 0
    text = page.read_text()
    a = text.index("`python bench/fake_table.py --part a` · full run · recorded")
    b = text.index("`python bench/fake_table.py --part b` · full run · recorded")
    assert a < text.index("sampling: ratio 1.02") < b < text.index("learning: ratio 0.98")
    assert text.count("<!-- bench:fake-table start -->") == 1


def test_recorded_refuses_an_unknown_bench_or_a_missing_file(results, bench_dir, tmp_path):
    argv = ["--bench-dir", str(bench_dir), "--out", str(tmp_path / "R.md")]
    with pytest.raises(SystemExit):
        results.main([*argv, "--recorded", "nope", str(tmp_path / "x"), ""])
    with pytest.raises(SystemExit):
        results.main([*argv, "--recorded", "fake-table", str(tmp_path / "missing.txt"), ""])
