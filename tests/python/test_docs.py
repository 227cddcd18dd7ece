"""The documentation points at things that exist, and the repository carries no private traces.

For README.md and every docs/**/*.md:
- every relative Markdown link [text](target) resolves to a file or folder (http(s), mailto and
  #anchors ignored; a #fragment is stripped);
- every repository path written in the text (backticks or plain) that starts with pkg/, scripts/,
  tests/, data/ or docs/ exists; a pattern with * must match at least one path; paths with
  placeholders (NAME, DIR, TEST, <...>, {...}) are skipped;
- a page name in backticks (`oedometer.md`, `../diagnosis.md`) resolves from the page's folder,
  docs/ or the repository root (names of files the scripts write, `report.md`, are outputs); a bare source file name in backticks (`noise.py`) exists somewhere
  under pkg/, scripts/ or tests/;
- every dotted module name rockfill.a.b... names a module: the longest prefix that is a module
  file under scripts/rockfill/ is at least rockfill.a (or rockfill.a is a name the package or its
  C++ module defines, e.g. rockfill.StabilityGuard).
For those pages and the sources under pkg/ and scripts/ (.py, .hpp, .cpp, .sh):
- no token that looks like a git commit hash (7-40 lowercase hex characters, at least one digit
  and one letter, standing alone);
- no path outside the repository (/work/, /home/, /tmp/, /root/, /mnt/, C:\\);
- no mention of the project's private specification or of the study's seed file.
The sources' references to docs/ pages must exist too.

Each test lists every finding in its assertion message, with file and line.
"""
import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PREFIXES = ("pkg", "scripts", "tests", "data", "docs")
OUTPUT_DIRS = ("out/", "runs/", "build/")
SOURCE_SUFFIXES = {".py", ".hpp", ".cpp", ".sh"}


def doc_files():
    return [ROOT / "README.md"] + sorted((ROOT / "docs").rglob("*.md"))


def source_files():
    files = []
    for d in ("pkg", "scripts"):
        files += [p for p in sorted((ROOT / d).rglob("*")) if p.is_file() and p.suffix in SOURCE_SUFFIXES]
    return files


def rel(p):
    return p.relative_to(ROOT).as_posix()


def lines_of(path):
    return path.read_text(encoding="utf-8", errors="replace").splitlines()


# ---------------------------------------------------------------- Markdown parsing helpers
FENCE = re.compile(r"^\s*(```|~~~)")
INLINE_CODE = re.compile(r"`[^`\n]*`")
LINK = re.compile(r"!?\[[^\]\n]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")


def prose_lines(path):
    """(line number, text) outside fenced code blocks."""
    out, fenced = [], False
    for n, line in enumerate(lines_of(path), 1):
        if FENCE.match(line):
            fenced = not fenced
            continue
        if not fenced:
            out.append((n, line))
    return out


def test_markdown_links_resolve():
    bad = []
    for f in doc_files():
        for n, line in prose_lines(f):
            for m in LINK.finditer(INLINE_CODE.sub("", line)):
                target = m.group(1)
                if re.match(r"^(https?:|mailto:|#)", target):
                    continue
                path = target.split("#", 1)[0]
                if not path:
                    continue
                if not (f.parent / path).exists():
                    bad.append(f"{rel(f)}:{n}: link to {target!r} does not resolve")
    assert not bad, "broken relative links:\n" + "\n".join(bad)


# ---------------------------------------------------------------- repository paths in the text
PATH_RE = re.compile(r"(?<![\w./\-])((?:%s)/[\w.\-/*{}<>]*)" % "|".join(PREFIXES))
PLACEHOLDER_TOKEN = re.compile(r"^[A-Z][A-Z_]*$")
REAL_CAPS = {"README", "LICENSE", "CHANGELOG"}


def is_placeholder(path):
    if any(c in path for c in "<>{}"):
        return True
    for token in re.split(r"[./\-_]", path):
        if token and PLACEHOLDER_TOKEN.match(token) and token not in REAL_CAPS:
            return True
    return False


def path_exists(path):
    if "*" in path:
        return any(ROOT.glob(path.rstrip("/")))
    return (ROOT / path).exists()


def mentioned_paths(text):
    for m in PATH_RE.finditer(text):
        p = m.group(1).rstrip(".,:;")
        if p.rstrip("/") in PREFIXES:
            continue  # the folder alone, e.g. "docs/"
        yield p


def test_repository_paths_exist():
    bad = []
    for f in doc_files():
        for n, line in enumerate(lines_of(f), 1):
            for p in mentioned_paths(line):
                if is_placeholder(p) or p.startswith(OUTPUT_DIRS):
                    continue
                if not path_exists(p):
                    bad.append(f"{rel(f)}:{n}: {p} does not exist")
    assert not bad, "paths named in the docs that the repository does not have:\n" + "\n".join(bad)


PAGE_IN_CODE = re.compile(r"`((?:\.\./|[\w\-]+/)*[\w\-]+\.md)(?:#[\w\-]*)?`")
FILE_IN_CODE = re.compile(r"`([\w\-]+\.(?:py|hpp|cpp|sh))`")


def written_markdown_names():
    """Markdown files the scripts write into their output folders (report.md, summary.md, ...):
    named in the docs as outputs, not as pages."""
    names = set()
    for f in (ROOT / "scripts").rglob("*.py"):
        names |= set(re.findall(r"[\"'/]([\w\-]+\.md)[\"']", f.read_text(encoding="utf-8", errors="replace")))
    return names


def shipped_files():
    """The files a fresh clone has: tracked by git, so that a local output under a git-ignored
    folder cannot hide a dangling name (the tree itself where git is not available)."""
    try:
        listed = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT,
                                capture_output=True, text=True, check=True).stdout.split("\n")
    except (OSError, subprocess.CalledProcessError):
        return None
    return {(ROOT / name).resolve() for name in listed if name}


SHIPPED = shipped_files()


def is_shipped(path):
    if SHIPPED is None:
        return path.exists()
    resolved = path.resolve()
    return resolved in SHIPPED or (resolved.is_dir() and any(resolved in f.parents for f in SHIPPED))


def test_page_and_file_names_in_backticks_exist():
    names = {p.name for d in ("pkg", "scripts", "tests") for p in (ROOT / d).rglob("*") if p.is_file()}
    outputs = written_markdown_names()
    bad = []
    for f in doc_files():
        for n, line in enumerate(lines_of(f), 1):
            for m in PAGE_IN_CODE.finditer(line):
                page = m.group(1)
                if is_placeholder(page) or Path(page).name in outputs:
                    continue
                if not any(is_shipped(base / page) for base in (f.parent, ROOT / "docs", ROOT)):
                    bad.append(f"{rel(f)}:{n}: page {page} not found (from {rel(f.parent)}, docs/ or the root)")
            for m in FILE_IN_CODE.finditer(line):
                if m.group(1) not in names:
                    bad.append(f"{rel(f)}:{n}: no file named {m.group(1)} under pkg/, scripts/ or tests/")
    assert not bad, "page or file names that do not exist:\n" + "\n".join(bad)


# ---------------------------------------------------------------- dotted module names
MODULE_RE = re.compile(r"(?<![\w.])rockfill((?:\.[A-Za-z_]\w*)+)")


def package_names():
    """Names the package defines at its top level: Python (scripts/rockfill/__init__.py) and the
    C++ module's exported names (string literals in pkg/**/*.cpp)."""
    names = set()
    init = ROOT / "scripts" / "rockfill" / "__init__.py"
    if init.exists():
        text = init.read_text(encoding="utf-8")
        names |= set(re.findall(r"^(?:def|class)\s+(\w+)", text, re.M))
        names |= set(re.findall(r"^(\w+)\s*=", text, re.M))
        for imported in re.findall(r"^\s*from\s+\S+\s+import\s+([^\n(#]+)", text, re.M):
            names |= set(re.findall(r"\b(\w+)\b", imported))
    for cpp in (ROOT / "pkg").rglob("*.cpp"):
        names |= set(re.findall(r'"([A-Za-z_]\w*)"', cpp.read_text(encoding="utf-8", errors="replace")))
    return names


def module_file(parts):
    base = ROOT / "scripts" / "rockfill" / Path(*parts)
    return base.with_suffix(".py").is_file() or (base / "__init__.py").is_file()


def check_module_name(dotted, top_names):
    parts = dotted.split(".")[1:]
    longest = 0
    for k in range(1, len(parts) + 1):
        if module_file(parts[:k]):
            longest = k
    if longest >= 1:
        return True
    return parts[0] in top_names


def test_module_names_resolve():
    top = package_names()
    bad = []
    for f in doc_files():
        for n, line in enumerate(lines_of(f), 1):
            for m in MODULE_RE.finditer(line):
                dotted = "rockfill" + m.group(1)
                if not check_module_name(dotted, top):
                    bad.append(f"{rel(f)}:{n}: {dotted}: no module scripts/rockfill/{m.group(1).split('.')[1]}... "
                               f"(nor a name the package defines)")
    assert not bad, "module names that do not resolve:\n" + "\n".join(bad)


# ---------------------------------------------------------------- traces that do not belong
HASH_RE = re.compile(r"\b[0-9a-f]{7,40}\b")
# Hex-looking tokens that are not commit hashes, with the reason. Empty today: add a pattern
# (a regex the whole token must match) and say why, e.g. a checksum printed in an example.
HASH_ALLOW = [
]
OUTSIDE_RE = re.compile(r"/work/|/home/|/tmp/|/root/|/mnt/|[A-Za-z]:\\\\|C:\\")
PRIVATE_RE = re.compile(r"\bSPEC(?:\.md)?\b|shared/seed|\bseed/\d{3}_[0-9a-f]{16}|\b\d{3}_[0-9a-f]{16}\.txt")
PRIVATE_DOCS_RE = re.compile(r"\bthe spec\b|\bspecification\b", re.I)


def scanned_files():
    return doc_files() + source_files()


def looks_like_hash(token):
    return (re.search(r"[0-9]", token) and re.search(r"[a-f]", token)
            and not any(re.fullmatch(p, token) for p in HASH_ALLOW))


def findings(files, check):
    """'file:line: message' for every message check(line, file) yields over the files' lines."""
    return [f"{rel(f)}:{n}: {msg}" for f in files for n, line in enumerate(lines_of(f), 1) for msg in check(line, f)]


def test_no_commit_hashes():
    bad = findings(scanned_files(), lambda line, f: [
        f"{m.group(0)!r} looks like a commit hash; explain in words instead"
        for m in HASH_RE.finditer(line) if looks_like_hash(m.group(0))])
    assert not bad, "commit hashes used as explanations:\n" + "\n".join(bad)


def test_no_paths_outside_the_repository():
    bad = findings(scanned_files(), lambda line, f: [
        f"a path outside the repository: {line.strip()[:120]}"] if OUTSIDE_RE.search(line) else [])
    assert not bad, "paths outside the repository:\n" + "\n".join(bad)


def test_no_private_documents():
    def private(line, f):
        if PRIVATE_RE.search(line) or (f.suffix == ".md" and PRIVATE_DOCS_RE.search(line)):
            yield f"names a document the repository does not contain: {line.strip()[:120]}"
    bad = findings(scanned_files(), private)
    assert not bad, "references to documents outside the repository:\n" + "\n".join(bad)


def test_sources_name_existing_pages():
    bad = findings(source_files(), lambda line, f: [
        f"{m.group(1)} does not exist" for m in re.finditer(r"(?<![\w./\-])(docs/[\w.\-/]*\.md)", line)
        if not (ROOT / m.group(1)).exists()])
    assert not bad, "pages named in the sources that docs/ does not have:\n" + "\n".join(bad)


@pytest.mark.parametrize("text, found", [
    ("see `pkg/dem/NoSuch.hpp` and scripts/rockfill/x.py.", ["pkg/dem/NoSuch.hpp", "scripts/rockfill/x.py"]),
    ("from out/docs/x and ../docs/y", []),
    ("data/protocols/DU50.{1,2,3}.json", ["data/protocols/DU50.{1"]),
])
def test_path_extraction(text, found):
    assert list(mentioned_paths(text)) == found


def test_helpers():
    assert is_placeholder("data/lab/TEST.csv") and is_placeholder("docs/<page>.md")
    assert not is_placeholder("docs/effects/README.md") and not is_placeholder("pkg/dem/ParallelBond.hpp")
    assert looks_like_hash("9486a61") and not looks_like_hash("deadbee") and not looks_like_hash("1234567")
    assert check_module_name("rockfill.diagnosis.emulator.GPEmulator", set())
    assert not check_module_name("rockfill.no_such_module.x", set())
    assert check_module_name("rockfill.StabilityGuard", {"StabilityGuard"})
