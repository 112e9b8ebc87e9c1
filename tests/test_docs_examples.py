"""Every code block of the tutorials runs, in order, in a fresh directory.

docs/tutorial.md and docs/plugin-tutorial.md are executed block by block (the convention is
stated at the top of each page):

- a ```` ```python ```` block runs in one namespace per page (blocks share variables);
- a ```` ```console ```` block is a terminal session: each ``$ musclebench ...`` line (with
  ``\\`` continuation lines) runs as ``python -m musclebench ...`` and must exit 0; the lines
  that follow a command are its expected output: each must appear in what the command printed
  (stdout and stderr; runs of spaces compare equal, ``…`` matches anything);
- a block right after ``<!-- docs-test: file PATH -->`` is written to PATH instead of run;
- a block right after ``<!-- docs-test: skip -->`` is not run (the page says why);
- other blocks (```` ```text ````, ```` ```toml ```` ...) are shown, not run.
"""
from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = ("tutorial.md", "plugin-tutorial.md")

FENCE = re.compile(r"^(?P<fence>`{3,})(?P<info>[^\n`]*)\n(?P<body>.*?)^(?P=fence)[ \t]*\n",
                   re.M | re.S)
MARKER = re.compile(r"<!--\s*docs-test:\s*(?P<what>skip|file)\s*(?P<arg>[^\s>]*)\s*-->\s*\Z")


@dataclass
class Block:
    lang: str
    body: str
    line: int                 # line of the opening fence in the page
    action: str               # "python", "console", "file", "skip" or "show"
    path: str = ""


def blocks(page: Path) -> list[Block]:
    text = page.read_text(encoding="utf-8")
    out, prev_end = [], 0
    for m in FENCE.finditer(text):
        lang = m.group("info").strip().split()[0] if m.group("info").strip() else ""
        line = text.count("\n", 0, m.start()) + 1
        marker = MARKER.search(text[prev_end:m.start()])
        prev_end = m.end()
        if marker and marker.group("what") == "file":
            assert marker.group("arg"), f"{page.name}:{line}: docs-test: file needs a PATH"
            out.append(Block(lang, m.group("body"), line, "file", marker.group("arg")))
        elif marker:
            out.append(Block(lang, m.group("body"), line, "skip"))
        elif lang in ("python", "console"):
            out.append(Block(lang, m.group("body"), line, lang))
        else:
            out.append(Block(lang, m.group("body"), line, "show"))
    return out


def sessions(body: str) -> list[tuple[str, list[str]]]:
    """(command, expected output lines) of a console block."""
    out: list[tuple[str, list[str]]] = []
    lines = body.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        if not line.startswith("$ "):
            raise AssertionError(f"console block: output before any command: {line!r}")
        cmd = line[2:]
        while cmd.endswith("\\"):
            i += 1
            cmd = cmd[:-1] + " " + lines[i].strip()
        i += 1
        expected = []
        while i < len(lines) and not lines[i].startswith("$ "):
            if lines[i].strip():
                expected.append(lines[i])
            i += 1
        out.append((cmd, expected))
    return out


def _squeeze(s: str) -> str:
    return re.sub(r"\s+", " ", s.strip())


def _pattern(expected: str) -> re.Pattern:
    parts = [re.escape(p) for p in _squeeze(expected).split("…")]
    return re.compile(".*".join(parts))


def run_console(block: Block, page: str, cwd: Path) -> None:
    for cmd, expected in sessions(block.body):
        argv = shlex.split(cmd)
        if argv[0] != "musclebench":
            raise AssertionError(f"{page}:{block.line}: only musclebench commands run; mark the "
                                 f"block <!-- docs-test: skip --> if {argv[0]!r} is to be shown")
        env = {**os.environ, "MPLBACKEND": "Agg", "COLUMNS": "200"}
        proc = subprocess.run([sys.executable, "-m", "musclebench", *argv[1:]], cwd=cwd,
                              capture_output=True, text=True, env=env, timeout=600)
        printed = proc.stdout + proc.stderr
        assert proc.returncode == 0, (f"{page}:{block.line}: `{cmd}` exited {proc.returncode}:"
                                      f"\n{printed}")
        got = [_squeeze(line) for line in printed.splitlines()]
        for want in expected:
            pat = _pattern(want)
            assert any(pat.fullmatch(g) for g in got), (
                f"{page}:{block.line}: `{cmd}` did not print the line shown in the page:\n"
                f"  {want}\nit printed:\n{printed}")


@pytest.mark.parametrize("page", PAGES)
def test_tutorial_blocks_run(page, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setattr(sys, "path", list(sys.path))   # a page may add its plugin to sys.path
    modules = set(sys.modules)
    namespace: dict = {"__name__": "__docs__"}
    all_blocks = blocks(ROOT / "docs" / page)
    ran = 0
    try:
        for block in all_blocks:
            start = time.perf_counter()
            if block.action == "file":
                dest = tmp_path / block.path
                dest.parent.mkdir(parents=True, exist_ok=True)
                dest.write_text(block.body, encoding="utf-8")
            elif block.action == "python":
                code = compile(block.body, f"{page}:{block.line}", "exec")
                exec(code, namespace)  # noqa: S102 - the page's own code
                ran += 1
            elif block.action == "console":
                run_console(block, page, tmp_path)
                ran += 1
            else:
                continue
            print(f"{page}:{block.line} {block.action} {time.perf_counter() - start:.1f} s")
    finally:
        import matplotlib.pyplot as plt

        plt.close("all")
        for name in set(sys.modules) - modules:   # the page's own modules (its plugin)
            origin = getattr(sys.modules[name], "__file__", None) or ""
            if origin.startswith((str(tmp_path), str(tmp_path.resolve()))):
                del sys.modules[name]
    assert ran >= 5, f"{page}: only {ran} blocks ran; is the fence syntax right?"


def test_conventions_stated():
    """Each page tells the reader which of its blocks are executed."""
    for page in PAGES:
        text = (ROOT / "docs" / page).read_text(encoding="utf-8")
        assert "tests/test_docs_examples.py" in text, page
