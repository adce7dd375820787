"""Every path into results/ that the documentation, the notebooks and the scripts name exists in
the tree, so a moved or removed folder cannot leave a dangling reference behind.

Scanned: README.md, docs/**/*.md, results/**/*.md, notebooks/*.ipynb (every cell) and
scripts/*.sh. A reference is a markdown link that resolves into results/, or any path written
``results/...`` (in backticks, code blocks, comments or code). Not checked:

- placeholders with angle brackets, ``results/current/<checkpoint>/...``;
- paths a command in the same file writes (after ``--out``, ``OUT=``, ``out="``, ``>`` or
  ``compare_as``), and anything under them;
- folders the index lists as removed (results/README.md, "Removed": they are in git history),
  and ``COMMIT:results/...`` revisions.

A relative link from a file under results/ to anywhere else must resolve too (those files move
with their folders).

``{a,b}`` is expanded and each checked; a ``*`` glob must match something."""

from __future__ import annotations

import fnmatch
import json
import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

TOKEN = re.compile(r"results/[\w.\-/{},*<>+]*")
LINK = re.compile(r"\]\(([^)\s]+)\)")
WRITES = re.compile(r"(?:--out[\s=]|OUT=|COMPARISON=|\bout=[\"']|> |compare_as )$")
REVISION = re.compile(r"[0-9a-f]{7,40}:$")


def scanned_files(root: Path) -> list[Path]:
    files = [root / "README.md", *sorted((root / "docs").rglob("*.md")), *sorted((root / "results").rglob("*.md")),
             *sorted((root / "notebooks").glob("*.ipynb")), *sorted((root / "scripts").glob("*.sh"))]
    return [f for f in files if f.is_file()]


def removed_names(root: Path) -> list[str]:
    """The names the index's "Removed" section lists (backticked, relative to results/)."""
    index = root / "results" / "README.md"
    if not index.is_file():
        return []
    section = index.read_text().partition("\n## Removed")[2].split("\n## ")[0]
    return [n.rstrip("/") for n in re.findall(r"`([^`\s]+)`", section) if "/" not in n.rstrip("/")]


def file_text(path: Path) -> str:
    if path.suffix == ".ipynb":
        cells = json.loads(path.read_text())["cells"]
        return "\n".join("".join(c["source"]) if isinstance(c["source"], list) else c["source"] for c in cells)
    return path.read_text()


def expand_braces(path: str) -> list[str]:
    m = re.search(r"\{([^{}]*)\}", path)
    if not m:
        return [path]
    return [e for alt in m.group(1).split(",") for e in expand_braces(path[:m.start()] + alt + path[m.end():])]


def _references(text: str) -> list[tuple[str, bool]]:
    """(path, written by this command) of every results/... token in ``text``."""
    refs = []
    for m in TOKEN.finditer(text):
        before = text[max(0, m.start() - 41):m.start()]
        if m.start() and (text[m.start() - 1].isalnum() or text[m.start() - 1] in "_./-") or REVISION.search(before):
            continue  # inside another path or word, or a path at a git revision
        for part in m.group(0).split("+"):
            part = part.rstrip(".,")
            while part.endswith("}") and part.count("}") > part.count("{"):
                part = part[:-1]  # the end of a shell ${...} around the path
            if part.startswith("results/"):
                refs.append((part, bool(WRITES.search(before))))
    return refs


def broken_paths(path: Path, root: Path = REPO) -> list[str]:
    """The results/ paths ``path`` names that exist nowhere under ``root`` and no rule excuses."""
    text = file_text(path)
    refs, broken_links = _references(text), []
    for target in LINK.findall(text):
        target = target.split("#")[0]
        if target and "://" not in target:
            resolved, base = (path.parent / target).resolve(), root.resolve()
            if resolved.is_relative_to(base / "results"):
                refs.append((resolved.relative_to(base).as_posix(), False))
            elif path.resolve().is_relative_to(base / "results") and not resolved.exists():
                broken_links.append(target)  # a link out of results/, from a file that moved with it
    written = [p.rstrip("/") for p, w in refs if w]
    removed = removed_names(root)
    broken = []
    for ref, _ in refs:
        if "<" in ref:
            continue
        for p in expand_braces(ref.rstrip("/")):
            if any(p == w or p.startswith(w + "/") or w.startswith(p + "/") for w in written):
                continue  # written by a command here, or a folder holding what one writes
            if any(fnmatch.fnmatch(p.split("/")[1], n) for n in removed):
                continue
            if not (any(root.glob(p)) if "*" in p else (root / p).exists()):
                broken.append(p)
    return sorted(set(broken + broken_links))


def test_every_results_path_the_docs_name_exists():
    problems = [f"{f.relative_to(REPO)}: {p}" for f in scanned_files(REPO) for p in broken_paths(f)]
    assert not problems, "paths to results/ that do not exist:\n" + "\n".join(problems)


def test_the_scanner_finds_a_broken_path(tmp_path):
    (tmp_path / "results" / "current" / "x" / "protocol").mkdir(parents=True)
    (tmp_path / "results" / "README.md").write_text("# Index\n\n## Removed\n\n`old/`, `cmp_*.md`.\n")
    (tmp_path / "docs").mkdir()
    doc = tmp_path / "docs" / "page.md"
    doc.write_text(
        "Kept: `results/current/x/protocol/` and [it](../results/current/x/protocol).\n"
        "Moved away: `results/stage15_protocol/sdp` and [there](../results/gone/README.md).\n"
        "Braces: `results/current/{x,y}/protocol`; glob: `results/current/*/protocol`, `results/none_*`.\n"
        "Generic: `results/current/<checkpoint>/protocol`; removed: `results/old/sdp`, `results/cmp_a.md`;\n"
        "history: `git show 190b8e0:results/stage9/sdp/results.md`.\n"
        "Out of results/: [a page](../docs/none.md).\n"
        "```bash\nsdp-drake eval --out results/new/sdp && sdp-drake compare results/new/sdp results/new/lcdp\n```\n")
    assert broken_paths(doc, tmp_path) == ["results/current/y/protocol", "results/gone/README.md",
                                           "results/new/lcdp", "results/none_*", "results/stage15_protocol/sdp"]
    assert broken_paths(doc, tmp_path) and scanned_files(tmp_path) == [doc, tmp_path / "results" / "README.md"]
    doc.write_text("Only `results/current/x/protocol`.\n")
    assert broken_paths(doc, tmp_path) == []
    moved = tmp_path / "results" / "evidence" / "q" / "README.md"  # a link out of results/, one level short
    moved.parent.mkdir(parents=True)
    moved.write_text("[the page](../../docs/page.md), [this](../../../docs/page.md), [index](../../README.md), "
                     "[gone](../../../docs/none.md)\n")
    assert broken_paths(moved, tmp_path) == ["../../../docs/none.md", "results/docs/page.md"]
