"""Every shell example in README.md and docs/*.md runs as written, in order, in a fresh directory.

Each document's ```bash blocks run one after another in one temporary directory, with the project's
``deskorg`` first on PATH, so that an example may use what an earlier one wrote and nothing else: every
input an example reads (a photo, measurements, a desk) is written by a command the page shows, and no
hidden step makes files for it.  An HTML comment of one line each, right above a block's fence
(invisible on GitHub), adjusts it for CI:

* ``<!-- docs-test: skip: REASON -->``: not run (a reason is required: a server, a cluster, the whole
  test suite);
* ``<!-- docs-test: replace "OLD" "NEW" -->`` (repeatable): run with OLD replaced by NEW, to make a long
  example small (the full-size command is the one shown);
* ``<!-- docs-test: expect "TEXT" -->`` (repeatable): TEXT must be in the block's output.  The quoted figures
  of an expensive example are checked this way when it runs at full size: with ``DESKORG_DOCS_FULL=1``
  replacements are ignored and every ``expect`` is checked (minutes to an hour); without it, a block with
  replacements has its ``expect`` lines skipped.

A block fails the test when any of its commands exits non-zero (``set -e -o pipefail``); the message
names the document and the line of the block.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FULL = os.environ.get("DESKORG_DOCS_FULL") == "1"
DIRECTIVE = re.compile(r"<!--\s*docs-test:\s*(.*?)\s*-->", re.S)
FENCE = re.compile(r"^```(\w*)\s*$")


@dataclass
class Block:
    doc: Path
    line: int
    code: str
    skip: str | None = None
    replace: list[tuple[str, str]] = field(default_factory=list)
    expect: list[str] = field(default_factory=list)

    def where(self) -> str:
        return f"{self.doc.relative_to(ROOT)}:{self.line}"


def blocks(doc: Path) -> list[Block]:
    """The ```bash blocks of ``doc`` in order, each with the docs-test directives just above it."""
    lines = doc.read_text(encoding="utf-8").splitlines()
    out, i = [], 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        j = i + 1
        while j < len(lines) and not lines[j].startswith("```"):
            j += 1
        if m.group(1) == "bash":
            b = Block(doc, i + 1, "\n".join(lines[i + 1:j]) + "\n")
            k = i - 1  # the directives: one-line comments right above the fence
            above = []
            while k >= 0 and lines[k].lstrip().startswith("<!-- docs-test:"):
                above.insert(0, lines[k])
                k -= 1
            for d in DIRECTIVE.findall("\n".join(above)):
                _directive(b, d)
            out.append(b)
        i = j + 1
    return out


def _directive(b: Block, text: str) -> None:
    m = re.match(r"(\w+):?\s*(.*)", text, re.S)
    kind, rest = m.group(1), m.group(2).strip()
    if kind == "skip":
        assert rest, f"{b.where()}: docs-test: skip needs a reason"
        b.skip = rest
    elif kind == "replace":
        old, new = shlex.split(rest)
        b.replace.append((old, new))
    elif kind == "expect":
        b.expect.append(shlex.split(rest)[0])
    else:
        raise AssertionError(f"{b.where()}: unknown docs-test directive {text!r}")


def _env(tmp: Path) -> dict[str, str]:
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MPLBACKEND="Agg",
               PYTHONPATH=str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""), HOME=str(tmp))
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    env.pop("DESKORG_ADMIN_TOKEN", None)
    return env


def run_document(doc: Path, tmp: Path) -> list[str]:
    """Run ``doc``'s examples in ``tmp``; returns one line per block, what ran and how long it took."""
    import time

    log = []
    env = _env(tmp)
    for b in blocks(doc):
        if b.skip:
            log.append(f"{b.where()}: skipped ({b.skip})")
            continue
        code = b.code
        small = bool(b.replace) and not FULL
        if small:
            for old, new in b.replace:
                assert old in code, f"{b.where()}: docs-test: replace {old!r}: not in the block"
                code = code.replace(old, new)
        script = "set -e -o pipefail\n" + code
        t0 = time.perf_counter()
        r = subprocess.run(["bash", "-c", script], cwd=tmp, env=env, capture_output=True, text=True,
                           timeout=3600 if FULL else 600)
        out = r.stdout + r.stderr
        assert r.returncode == 0, f"{b.where()}: exit status {r.returncode}\n--- script\n{script}\n--- output\n{out[-4000:]}"
        if not small:
            for text in b.expect:
                assert text in out, f"{b.where()}: expected {text!r} in the output (a quoted figure drifted?)\n{out[-4000:]}"
        log.append(f"{b.where()}: ok in {time.perf_counter() - t0:.1f} s{' (smaller sizes)' if small else ''}")
    return log


def test_directives_are_read():
    names = {b.doc.name for d in DOCS for b in blocks(d)}
    assert "README.md" in names


@pytest.mark.slow
@pytest.mark.parametrize("doc", [d for d in DOCS if blocks(d)], ids=lambda d: d.name)
def test_every_shell_example_runs_as_written(doc, tmp_path):
    for line in run_document(doc, tmp_path):
        print(line)


def test_the_mln_format_example_parses_as_shown():
    # docs/mln-format.md's first example (a fenced block without a language) is a whole .mln file
    from deskorg.mln import parse_mln

    text = (ROOT / "docs" / "mln-format.md").read_text(encoding="utf-8")
    example = re.search(r"```\n(// domains: .*?)```", text, re.S).group(1)
    mln = parse_mln(example, "docs/mln-format.md")
    assert {"Smokes", "Cancer", "quad", "flies"} <= set(mln.predicates)


def test_no_example_has_a_hidden_step_that_makes_its_inputs():
    # a "before" hook (the old way to make photo.png, measurements.csv, now.jsonl) is refused as unknown
    with pytest.raises(AssertionError, match="unknown docs-test directive"):
        _directive(Block(ROOT / "README.md", 1, ""), 'before: python make_inputs.py')
    for doc in DOCS:
        assert "docs-test: before" not in doc.read_text(encoding="utf-8"), doc
