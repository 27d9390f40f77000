"""docs/benchmarks.md: every table of figures sits in a section that says when it was
measured (a YYYY-MM-DD date) and how to measure it again (a command: a fenced block, or
inline ``python ...``, ``snakemake ...`` or ``pytest ...``), and every script those
commands run is in the repository.

A section runs from a heading (of any level) to the next. A table is a Markdown pipe
table, or a fenced block that holds no command (figures laid out as text).
"""

import datetime
import re
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "benchmarks.md"
DATE = re.compile(r"\b(\d{4}-\d{2}-\d{2})\b")
HEADING = re.compile(r"^#{1,6}\s")
COMMAND = re.compile(r"^(python|snakemake|pytest)\s")
SCRIPT = re.compile(r"(?<![\w/.-])((?:[\w.-]+/)+[\w.-]+\.py)\b")


@dataclass
class Section:
    """One heading's text: ``prose`` (the lines outside fenced blocks), ``commands``
    (each a command line, continuation lines joined) and ``tables`` (the line number,
    from 1, where each table starts)."""
    title: str
    line: int
    prose: list[str] = field(default_factory=list)
    commands: list[str] = field(default_factory=list)
    tables: list[int] = field(default_factory=list)


def fenced_commands(body: list[str]) -> list[str]:
    """The command lines of a fenced block, ``\\``-continued lines joined, comments and
    other lines left out."""
    joined = re.sub(r"\\\n\s*", " ", "\n".join(body))
    lines = (" ".join(re.sub(r"\s#.*$", "", line).split()) for line in joined.splitlines())
    return [line for line in lines if COMMAND.match(line)]


def inline_commands(prose: list[str]) -> list[str]:
    """The inline code spans of ``prose`` that are commands, line breaks inside a span
    read as spaces."""
    spans = re.findall(r"`([^`]+)`", "\n".join(prose))
    return [" ".join(span.split()) for span in spans if COMMAND.match(" ".join(span.split()))]


def sections(text: str) -> list[Section]:
    """The sections of a Markdown document, the text before its first heading as one
    titled ``(top)``."""
    found = [Section("(top)", 1)]
    fence = None                     # (line number, body) of the open fenced block
    previous_table = False
    for number, line in enumerate(text.splitlines(), start=1):
        here = found[-1]
        if fence is not None:
            if line.startswith("```"):
                commands = fenced_commands(fence[1])
                here.commands += commands
                if not commands:
                    here.tables.append(fence[0])
                fence = None
            else:
                fence[1].append(line)
            continue
        if line.startswith("```"):
            fence = (number, [])
        elif HEADING.match(line):
            found.append(Section(line.lstrip("#").strip(), number))
        else:
            here.prose.append(line)
            if line.startswith("|") and not previous_table:
                here.tables.append(number)
        previous_table = fence is None and line.startswith("|")
    if fence is not None:
        raise ValueError(f"the fenced block of line {fence[0]} is not closed")
    for section in found:
        section.commands += inline_commands(section.prose)
    return found


def real_date(text: str) -> bool:
    """Whether ``text`` (YYYY-MM-DD) is a day of the calendar."""
    try:
        datetime.date.fromisoformat(text)
    except ValueError:
        return False
    return True


def problems(text: str, root: Path) -> list[str]:
    """What a benchmarks document lacks: per table, its section's date or command; per
    command, the scripts under ``root`` it names."""
    found = []
    for section in sections(text):
        dates = DATE.findall("\n".join(section.prose))
        found += [f"'{section.title}' (line {section.line}): no such date {date}"
                  for date in dates if not real_date(date)]
        dates = [date for date in dates if real_date(date)]
        for table in section.tables:
            if not dates:
                found.append(f"the table of line {table} ('{section.title}') has no date")
            if not section.commands:
                found.append(f"the table of line {table} ('{section.title}') has no command")
        for command in section.commands:
            found += [f"'{section.title}' (line {section.line}): {command.split()[0]} runs "
                      f"{script}, which is not in the repository"
                      for script in SCRIPT.findall(command) if not (root / script).is_file()]
    return found


def test_every_table_has_its_date_and_command_and_the_scripts_exist():
    assert problems(DOC.read_text(encoding="utf-8"), ROOT) == []


def test_the_doc_has_the_tables_this_reads():
    found = sections(DOC.read_text(encoding="utf-8"))
    assert sum(len(s.tables) for s in found) >= 15
    assert any("tests/benchmarks/bench_workflow.py" in c for s in found for c in s.commands)


def test_every_benchmark_the_doc_names_exists():
    named = set(re.findall(r"\bbench_\w+\.py\b", DOC.read_text(encoding="utf-8")))
    assert named
    assert sorted(n for n in named if not (ROOT / "tests" / "benchmarks" / n).is_file()) == []


def test_the_checker_sees_a_table_without_date_or_command(tmp_path):
    (tmp_path / "tests").mkdir()
    (tmp_path / "tests" / "there.py").write_text("")
    doc = ("# Measurements\n\n"
           "## Dated and run\n\n2026-12-20, `python tests/there.py\n--fast`:\n\n"
           "| a | b |\n|---|---|\n| 1 | 2 |\n\n"
           "## Undated\n\n```sh\n# a comment\npython tests/gone.py \\\n    --x 1\n```\n\n"
           "```\n  a   b\n  1   2\n```\n\n"
           "### Unrun\n\n2026-02-30:\n\n| a |\n|---|\n| 1 |\n")
    found = sections(doc)
    assert [s.title for s in found] == ["(top)", "Measurements", "Dated and run", "Undated",
                                        "Unrun"]
    assert found[2].commands == ["python tests/there.py --fast"]
    assert found[3].commands == ["python tests/gone.py --x 1"] and found[3].tables == [20]
    assert problems(doc, tmp_path) == [
        "the table of line 20 ('Undated') has no date",
        "'Undated' (line 12): python runs tests/gone.py, which is not in the repository",
        "'Unrun' (line 25): no such date 2026-02-30",
        "the table of line 29 ('Unrun') has no date",
        "the table of line 29 ('Unrun') has no command",
    ]
