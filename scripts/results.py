"""Regenerate docs/RESULTS.md from every benchmark of the project that exists.

    python scripts/results.py                  # every bench/*.py, full runs
    python scripts/results.py --quick          # each bench's quick mode (a smoke run)
    python scripts/results.py --only env baselines
    python scripts/results.py --skip speech --timeout 1800

Each bench runs as its own process (``python bench/NAME.py [args]``) in the repository root;
its standard output becomes one section of the page, with an anchor (``#bench-NAME``), the
command, the machine, the date, the wall time and the exit status. Markdown tables and headings
in the output are kept as Markdown; everything else goes into a text block. A bench that
fails or times out gets a section saying so (with the end of its stderr), and the script exits
non-zero after writing the page. With ``--only`` / ``--skip``, sections of benches that were not
run are kept from the existing page, so the page stays whole.

``--recorded NAME FILE ARGS`` takes a section from the saved standard output (FILE) of a run of
``python bench/NAME.py ARGS`` made earlier, by hand, instead of running it again (a bench that
takes an hour); the section says so, and its date is the file's.

The benches known by name get their quick arguments from `KNOWN`; any other ``bench/*.py`` is
run too: with ``--quick`` if its source mentions that flag (and ``--markdown`` likewise).
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from cye.machine import machine_line

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Bench:
    """A benchmark script and how to run it."""

    name: str
    title: str
    full: tuple[str, ...] = ()
    quick: tuple[str, ...] | None = None  # None: "--quick" if the script knows it


#: Benchmarks known by name, in page order (file bench/<file>.py); others follow, sorted.
KNOWN: dict[str, Bench] = {
    "env_throughput": Bench("env", "Env throughput", (), ("--seconds", "0.5")),
    "recognizers": Bench("recognizers", "Gesture recognisers"),
    "speech": Bench("speech", "Speech commands"),
    "intention": Bench("intention", "Intention recognition"),
    "coverage": Bench("coverage", "Whole-room coverage and dead reckoning"),
    "scenarios": Bench("scenarios", "Scenarios"),
    "baselines": Bench("baselines", "Training baselines"),
    "rllib": Bench("rllib", "Training on Ray RLlib"),
    "console": Bench("console", "Live console in the browser"),
    "recordings": Bench("recordings", "Recordings and replay"),
    "library": Bench("library", "Program library under concurrent writers"),
    "soak": Bench("soak", "Soak: a long session under steady noise"),
}


@dataclass(frozen=True)
class Section:
    """One bench's part of the page."""

    name: str
    title: str
    status: str
    text: str


START = "<!-- bench:{name} start -->"
END = "<!-- bench:{name} end -->"


def discover(bench_dir: Path) -> list[tuple[Path, Bench]]:
    """Every bench script in `bench_dir`: the known ones in `KNOWN` order, then the rest."""
    found = {p.stem: p for p in sorted(bench_dir.glob("*.py")) if not p.name.startswith("_")}
    ordered = [(found.pop(stem), b) for stem, b in KNOWN.items() if stem in found]
    ordered += [
        (p, Bench(stem.replace("_", "-"), stem.replace("_", " ").capitalize()))
        for stem, p in found.items()
    ]
    return ordered


def arguments(path: Path, bench: Bench, quick: bool) -> list[str]:
    """The command-line arguments for one run of `bench`."""
    source = path.read_text(errors="replace")
    args = list(bench.full)
    if quick:
        if bench.quick is not None:
            args = list(bench.quick)
        elif "--quick" in source:
            args = ["--quick"]
    if "--markdown" in source and "--markdown" not in args:
        args.append("--markdown")
    return args


def to_markdown(text: str) -> str:
    """A bench's output as Markdown: tables and headings kept (headings demoted below the
    section's), every other run of lines in a text block."""
    out: list[str] = []
    plain: list[str] = []

    def flush() -> None:
        while plain and not plain[-1].strip():
            plain.pop()
        while plain and not plain[0].strip():
            plain.pop(0)
        if plain:
            out.extend(["```text", *plain, "```", ""])
        plain.clear()

    lines = text.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i].rstrip()
        if line.lstrip().startswith("|") and line.rstrip().endswith("|"):
            flush()
            while i < len(lines) and lines[i].lstrip().startswith("|"):
                out.append(lines[i].strip())
                i += 1
            out.append("")
            continue
        heading = re.match(r"^(#{1,4})\s+(\S.*)$", line)
        if heading:
            flush()
            out.extend([f"{'#' * min(len(heading.group(1)) + 2, 6)} {heading.group(2)}", ""])
        else:
            plain.append(line)
        i += 1
    flush()
    return "\n".join(out).rstrip() + "\n"


def without_local_paths(text: str, root: Path) -> str:
    """`text` with this checkout's absolute path (and the home folder) made relative, so the
    page names no folder of the machine it was written on."""
    text = text.replace(f"{root.resolve()}/", "").replace(str(root.resolve()), ".")
    return text.replace(f"{Path.home()}/", "~/")


def command_line(path: Path, args: list[str], cwd: Path) -> str:
    """How the page names a run: ``python bench/NAME.py ARGS`` (relative to the checkout)."""
    rel = path.relative_to(cwd) if path.is_relative_to(cwd) else path
    return " ".join(["python", str(rel), *args])


def section(bench: Bench, lines: list[str]) -> str:
    """One bench's part of the page: its markers, anchor and heading around `lines`."""
    return "\n".join(
        [
            START.format(name=bench.name),
            f'<a id="bench-{bench.name}"></a>',
            "",
            f"## {bench.title}",
            "",
            *lines,
            END.format(name=bench.name),
        ]
    )


def output_markdown(stdout: str) -> str:
    """A bench's standard output on the page (Markdown), or a note that it printed nothing."""
    return to_markdown(stdout) if stdout.strip() else "_(no output)_\n"


def run_bench(
    path: Path, bench: Bench, quick: bool, timeout: float, cwd: Path
) -> tuple[str, bool, str]:
    """Run one bench; return (its section of the page, whether it succeeded, a status word)."""
    args = arguments(path, bench, quick)
    command = command_line(path, args, cwd)
    date = time.strftime("%Y-%m-%d %H:%M %Z")
    print(f"[results] {command}", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    env.setdefault("MUJOCO_GL", "egl")
    try:
        proc = subprocess.run(
            [sys.executable, str(path), *args],
            cwd=cwd,
            env=env,
            capture_output=True,
            text=True,
            timeout=timeout,
            stdin=subprocess.DEVNULL,
        )
        stdout, stderr, code = proc.stdout, proc.stderr, proc.returncode
        status = "ok" if code == 0 else f"failed (exit {code})"
    except subprocess.TimeoutExpired as err:
        stdout = err.stdout.decode(errors="replace") if isinstance(err.stdout, bytes) else ""
        stderr = err.stderr.decode(errors="replace") if isinstance(err.stderr, bytes) else ""
        code, status = -1, f"timed out after {timeout:.0f} s"
    wall = time.perf_counter() - t0
    stdout, stderr = without_local_paths(stdout, cwd), without_local_paths(stderr, cwd)
    lines = [
        f"`{command}` · {'quick' if quick else 'full'} run · {status} · {wall:.0f} s  ",
        f"machine: {machine_line()} · date: {date}",
        "",
        output_markdown(stdout),
    ]
    if code != 0:
        tail = "\n".join(stderr.strip().splitlines()[-15:])
        lines += [
            "**This bench did not finish cleanly.** End of its stderr:",
            "",
            "```text",
            tail,
            "```",
            "",
        ]
    return section(bench, lines), code == 0, status


def recorded_section(bench: Bench, path: Path, runs: list[tuple[Path, str]], cwd: Path) -> str:
    """A bench's section from the saved outputs of earlier runs of it (`--recorded`, once per
    run: e.g. one run per part of a bench too long to run whole), in the order given."""
    lines: list[str] = []
    for output, args in runs:
        command = command_line(path, args.split(), cwd)
        date = time.strftime("%Y-%m-%d %H:%M %Z", time.localtime(output.stat().st_mtime))
        stdout = without_local_paths(output.read_text(errors="replace"), cwd)
        mode = "quick" if "--quick" in args.split() else "full"
        lines += [
            f"`{command}` · {mode} run · recorded (its output, saved when it ran; wall time as "
            "the bench prints it)  ",
            f"date: {date}",
            "",
            output_markdown(stdout),
        ]
    return section(bench, lines)


def previous_sections(page: Path) -> dict[str, str]:
    """The sections of an existing page, by bench name."""
    if not page.is_file():
        return {}
    text = page.read_text()
    found = {}
    for m in re.finditer(
        r"<!-- bench:(?P<name>[\w-]+) start -->.*?<!-- bench:(?P=name) end -->", text, flags=re.S
    ):
        found[m.group("name")] = m.group(0)
    return found


def kept_status(section: str) -> str:
    """The status line of a section kept from an earlier page: "ok, full run of DATE"."""
    head = re.search(r"· (full|quick) run · (.*?) · \d+ s", section)
    date = re.search(r"date: ([^\n]*)", section)
    if head is None and re.search(r"· (full|quick) run · recorded", section):
        return f"recorded run of {date.group(1).strip() if date else '?'}"
    if not head:
        return "kept from the previous page"
    return f"{head.group(2)}, {head.group(1)} run of {date.group(1).strip() if date else '?'}"


def build_page(sections: list[Section]) -> str:
    """The whole page: a header, a table of contents, the sections."""
    head = [
        "# Results",
        "",
        "Every benchmark of the project, regenerated by one command: "
        "`python scripts/results.py` (`--quick` for each bench's smoke run; `--only NAME ...` or "
        "`--skip NAME ...` to rerun some, keeping the other sections). Do not edit by hand: each "
        "section is the benchmark's own output, with its command, mode (full or quick), machine "
        "and date. Timings were taken on a machine shared with other work unless a section says "
        "otherwise.",
        "",
        f"Page written {time.strftime('%Y-%m-%d %H:%M %Z')} on {machine_line()}.",
        "",
        "| benchmark | section | status |",
        "|---|---|---|",
    ]
    for sec in sections:
        head.append(f"| {sec.title} | [#bench-{sec.name}](#bench-{sec.name}) | {sec.status} |")
    body = [sec.text for sec in sections]
    return "\n".join(head) + "\n\n" + "\n\n".join(body) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Run the benches and write the page; 0 if every bench that ran succeeded."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="each bench's quick mode")
    ap.add_argument("--only", nargs="+", default=None, metavar="NAME", help="run only these")
    ap.add_argument("--skip", nargs="+", default=[], metavar="NAME", help="do not run these")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "RESULTS.md")
    ap.add_argument("--bench-dir", type=Path, default=ROOT / "bench")
    ap.add_argument("--timeout", type=float, default=3600.0, help="seconds per bench (3600)")
    ap.add_argument("--list", action="store_true", help="list the benches and exit")
    ap.add_argument("--recorded", nargs=3, action="append", default=[],
                    metavar=("NAME", "FILE", "ARGS"),
                    help="use FILE, the saved output of `python bench/NAME.py ARGS`, for NAME "
                    "(given again for NAME: its section shows each run, in order)")
    args = ap.parse_args(argv)

    benches = discover(args.bench_dir)
    names = [b.name for _, b in benches]
    if args.list:
        for path, b in benches:
            print(f"{b.name:14s} {path}")
        return 0
    recorded: dict[str, list[tuple[Path, str]]] = {}
    for name, file, bench_args in args.recorded:
        if name not in names:
            ap.error(f"--recorded: no bench named {name!r}; there are: {', '.join(names)}")
        if not Path(file).is_file():
            ap.error(f"--recorded {name}: no file {file!r}")
        recorded.setdefault(name, []).append((Path(file), bench_args))
    for wanted in (args.only or []) + args.skip:
        if wanted not in names:
            ap.error(f"no bench named {wanted!r}; there are: {', '.join(names)}")
    old = previous_sections(args.out)
    cwd = args.bench_dir.resolve().parent
    sections: list[Section] = []
    ok = True
    for path, bench in benches:
        run = (args.only is None or bench.name in args.only) and bench.name not in args.skip
        if bench.name in recorded:
            text = recorded_section(bench, path.resolve(), recorded[bench.name], cwd)
            status = "recorded run"
        elif run:
            text, good, status = run_bench(path.resolve(), bench, args.quick, args.timeout, cwd)
            status = f"{status}, {'quick' if args.quick else 'full'} run (this time)"
            ok &= good
        elif bench.name in old:
            text = old[bench.name]
            status = kept_status(text)
        else:
            text = section(
                bench, [f"_Not run yet: `python scripts/results.py --only {bench.name}`._"]
            )
            status = "not run"
        sections.append(Section(bench.name, bench.title, status, text))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_suffix(".md.tmp")
    tmp.write_text(build_page(sections))
    tmp.replace(args.out)
    print(f"[results] wrote {args.out}", file=sys.stderr)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
