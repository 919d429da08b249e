#!/usr/bin/env python3
"""Checks the relative links and #anchors of the project's Markdown files.

    tests/tools/check_links.py [--root DIR] [FILE.md ...]

Without FILE arguments it checks README.md, CHANGELOG.md, dds/README.md and
docs/*.md under the root (default: the repository this script is in).

For every link [text](target), image ![alt](target) and reference
definition [name]: target outside code blocks and code spans:

* an absolute URL (http:, https:, mailto:, ...) is not checked;
* a relative path must exist, relative to the file that holds the link;
* an anchor (#name, alone or after a path to a .md file) must match a
  heading of the target file by GitHub's rules: the heading's text
  lowercased, every character that is not a letter, digit, space, '-' or
  '_' removed, each space turned into '-'; a repeated slug gets -1, -2, ...
  An explicit <a name="..."> or id="..." also counts.

Prints each broken link as FILE:LINE: message and exits 1 if there is any,
0 otherwise, 2 on bad arguments. Standard library only.
"""
import argparse
import os
import re
import sys
import urllib.parse

FENCE = re.compile(r"^\s{0,3}(`{3,}|~{3,})")
ATX = re.compile(r"^\s{0,3}(#{1,6})\s+(.*?)\s*#*\s*$")
SETEXT = re.compile(r"^\s{0,3}(=+|-+)\s*$")
CODE_SPAN = re.compile(r"(`+)(.+?)\1")
# [text](target) and ![alt](target); the text may hold one level of brackets.
INLINE = re.compile(r"!?\[(?:[^\[\]]|\[[^\[\]]*\])*\]\(\s*(<[^>]*>|[^()\s]*(?:\([^()\s]*\)[^()\s]*)*)(?:\s+(?:\"[^\"]*\"|'[^']*'|\([^)]*\)))?\s*\)")
REFDEF = re.compile(r"^\s{0,3}\[[^\]]+\]:\s*(<[^>]*>|\S+)")
HTML_ANCHOR = re.compile(r"<a\s[^>]*(?:name|id)\s*=\s*[\"']([^\"']+)[\"']", re.I)
SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")


def strip_markup(text):
    """The text of a heading as GitHub renders it (before the slug)."""
    text = re.sub(r"!\[([^\]]*)\]\([^)]*\)", r"\1", text)  # images: their alt text
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", text)  # links: their text
    text = re.sub(r"<[^>]+>", "", text)  # HTML tags
    text = text.replace("`", "")
    return text


def slug(text):
    text = strip_markup(text).strip().lower()
    text = "".join(ch for ch in text if ch.isalnum() or ch in " -_")
    return text.replace(" ", "-")


def scan(path):
    """Returns (anchors, links): the set of anchors, and (line, target) pairs."""
    with open(path, encoding="utf-8") as f:
        lines = f.read().split("\n")
    anchors, counts, links = set(), {}, []
    fence = None
    prev_plain = None  # the previous line, if it could be a setext heading's text

    def add_heading(text):
        s = slug(text)
        n = counts.get(s, 0)
        counts[s] = n + 1
        anchors.add(s if n == 0 else f"{s}-{n}")

    for no, line in enumerate(lines, 1):
        m = FENCE.match(line)
        if fence is not None:
            if m and m.group(1)[0] == fence[0] and len(m.group(1)) >= len(fence):
                fence = None
            continue
        if m:
            fence = m.group(1)
            prev_plain = None
            continue
        h = ATX.match(line)
        if h:
            add_heading(h.group(2))
            prev_plain = None
        elif SETEXT.match(line) and prev_plain is not None:
            add_heading(prev_plain)
            prev_plain = None
            continue
        else:
            s = line.strip()
            prev_plain = s if s and not s.startswith(("|", ">", "-", "*", "+")) and not re.match(r"\d+[.)]\s", s) else None
        for a in HTML_ANCHOR.findall(line):
            anchors.add(a)
        text = CODE_SPAN.sub(lambda c: " " * len(c.group(0)), line)
        for t in INLINE.finditer(text):
            links.append((no, t.group(1)))
        r = REFDEF.match(text)
        if r:
            links.append((no, r.group(1)))
    return anchors, links


def check(files, root):
    cache = {}

    def anchors_of(path):
        if path not in cache:
            cache[path] = scan(path)[0]
        return cache[path]

    broken = []
    for path in files:
        _, links = scan(path)
        rel = os.path.relpath(path, root)
        for no, target in links:
            target = target.strip()
            if target.startswith("<") and target.endswith(">"):
                target = target[1:-1]
            if not target or SCHEME.match(target) or target.startswith("//"):
                continue
            file_part, _, anchor = target.partition("#")
            file_part = urllib.parse.unquote(file_part)
            anchor = urllib.parse.unquote(anchor)
            dest = os.path.normpath(os.path.join(os.path.dirname(path), file_part)) if file_part else path
            if not os.path.exists(dest):
                broken.append(f"{rel}:{no}: {target}: no such file {os.path.relpath(dest, root)}")
                continue
            if not anchor:
                continue
            if os.path.isdir(dest) or not dest.endswith(".md"):
                broken.append(f"{rel}:{no}: {target}: an anchor into a file that is not Markdown")
                continue
            if anchor not in anchors_of(dest):
                broken.append(f"{rel}:{no}: {target}: no heading '#{anchor}' in {os.path.relpath(dest, root)}")
    return broken


def main():
    ap = argparse.ArgumentParser(description="check relative links and anchors in Markdown files")
    ap.add_argument("--root", default=os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..")))
    ap.add_argument("files", nargs="*")
    args = ap.parse_args()
    root = os.path.abspath(args.root)
    if args.files:
        files = [os.path.abspath(f) for f in args.files]
    else:
        files = [os.path.join(root, f) for f in ("README.md", "CHANGELOG.md", os.path.join("dds", "README.md"))]
        docs = os.path.join(root, "docs")
        if os.path.isdir(docs):
            files += sorted(os.path.join(docs, f) for f in os.listdir(docs) if f.endswith(".md"))
        files = [f for f in files if os.path.exists(f)]
    missing = [f for f in files if not os.path.isfile(f)]
    if missing:
        print(f"check_links.py: no such file: {', '.join(missing)}", file=sys.stderr)
        return 2
    broken = check(files, root)
    for b in broken:
        print(b)
    print(f"check_links.py: {len(files)} files, {len(broken)} broken link(s)", file=sys.stderr)
    return 1 if broken else 0


if __name__ == "__main__":
    sys.exit(main())
