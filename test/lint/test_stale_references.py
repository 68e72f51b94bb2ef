# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""
Every repository path that the docs and the package's docstrings and comments name exists.

Read: README.md, docs/*.md, test/README.md, benchmarks/*.md, validation/**/*.md, and
the docstrings and comments of yaw_predictor/**/*.py (other string literals are data,
such as default output paths, not references).

A reference is:
- a markdown link target, resolved from the doc's own folder (web links and anchors
  alone are not read);
- a path with a slash whose first part is a folder at the top of the repository, of
  the package or of test/ (`docs/maps.md`, `theory/kernels.py`, `unit/conftest.py`),
  resolved from the repository root, the package, test/ or the text's own folder (in
  the package, also each folder above it). Paths the product writes (out/, DIR/) and
  machine paths (~/, /tmp/, .venv/, install/) start with no such folder and are not
  read;
- a bare file name ending in .py or .md (`grid.py`, `theory.md`): a file of that name
  somewhere in the repository (a weak check: a name that another folder still holds
  passes);
- a dotted module name `yaw_predictor.a.b`: each part a subpackage or module, and a
  name after the last module (`yaw_predictor.theory.kernels.eq28_delta`) defined in it.

Documents outside the repository (the project's shared notes) cannot be opened by a
user of it, so a bare `physics.md` or `spec.md` fails like any other missing file.
"""

import ast
import io
from pathlib import Path
import re
import tokenize

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / 'yaw_predictor'
SKIP = {'.venv', 'build', 'install', 'log', '.git', 'out', '__pycache__'}
# What the product writes, named bare in the docs (replay's report).
OUTPUT_NAMES = {'report.md'}
# References allowed although they name no file here: none.
ALLOWED = set()

LINK = re.compile(r'\[([^\]]*)\]\(([^)\s]+)(?:\s+"[^"]*")?\)')
TOKEN = re.compile(r'[A-Za-z0-9_.~/-]+')
DOTTED = re.compile(r'\byaw_predictor(?:\.[A-Za-z_]\w*)+')
BARE = re.compile(r'^[A-Za-z0-9_-]+\.(?:py|md)$')


def _tree_files():
    for p in ROOT.rglob('*'):
        rel = p.relative_to(ROOT)
        if not SKIP.intersection(rel.parts) and not rel.parts[0].startswith('.'):
            yield p
    yield from (ROOT / '.ci').glob('*')


def _roots():
    """Return the folder names a repository path may start with."""
    names = {p.name for p in ROOT.iterdir() if p.name not in SKIP}
    for base in (PACKAGE, ROOT / 'test'):
        names |= {p.name for p in base.iterdir() if p.is_dir() and p.name not in SKIP}
    return names


ROOTS = _roots()
BASENAMES = {p.name for p in _tree_files() if p.is_file()}


def _exists(rel, bases):
    rel = rel.rstrip('/')
    # `analysis/replay/offline.predict_flight`: a module path and a name in it.
    head, dot, name = rel.rpartition('/')[2].partition('.')
    module = rel.rpartition('/')[0] + '/' + head + '.py'
    return any((b / rel).exists() or (dot and (b / module).is_file()
                                      and _defines(b / module, name.split('.')[0]))
               for b in bases)


def _module_ok(dotted):
    """Tell whether yaw_predictor.a.b[.name] names modules that exist (and the name)."""
    parts = dotted.split('.')[1:]
    here = PACKAGE
    for i, part in enumerate(parts):
        if (here / part).is_dir():
            here = here / part
            continue
        if (here / f'{part}.py').is_file():
            module = here / f'{part}.py'
            rest = parts[i + 1:]
            return not rest or _defines(module, rest[0])
        init = here / '__init__.py'
        return init.is_file() and _defines(init, part)
    return True


def _defines(path, name):
    text = path.read_text(encoding='utf-8')
    return re.search(rf'^\s*(?:def|class)\s+{name}\b|^\s*{name}\s*[:=]|'
                     rf'^\s*(?:from\s+\S+\s+)?import\s[^\n]*\b{name}\b|'
                     rf'[\'"]{name}[\'"]', text, re.M) is not None


def stale_references(text, folder, in_package=False):
    """Return the references of `text` (a doc or comment in `folder`) that do not exist."""
    bases = [ROOT, PACKAGE, ROOT / 'test', folder]
    if in_package:
        bases += list(folder.parents)
    stale = []
    for _, target in LINK.findall(text):
        path = target.split('#')[0]
        if not path or re.match(r'^[a-z]+:', path):
            continue
        if not (folder / path).exists():
            stale.append(target)
    text = LINK.sub(r'[\1]', text)   # a link's target is read once, as a link
    for dotted in DOTTED.findall(text):
        if not _module_ok(dotted):
            stale.append(dotted)
    for token in TOKEN.findall(text):
        token = token.rstrip('.,:;')
        if token.startswith('yaw_predictor.') or not token:
            continue
        if '/' in token:
            first = token.split('/')[0]
            if first in ROOTS and not _exists(token, bases):
                stale.append(token)
        elif BARE.match(token) and token not in OUTPUT_NAMES:
            found = token in BASENAMES
            if not found:
                stale.append(token)
    return stale


def _docs():
    paths = [ROOT / 'README.md', ROOT / 'test' / 'README.md']
    paths += sorted((ROOT / 'docs').glob('*.md')) + sorted((ROOT / 'benchmarks').glob('*.md'))
    paths += sorted((ROOT / 'validation').rglob('*.md'))
    return paths


def source_text(path):
    """Return the docstrings and comments of a Python source, joined by newlines."""
    src = path.read_text(encoding='utf-8')
    parts = []
    for node in ast.walk(ast.parse(src, str(path))):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            doc = ast.get_docstring(node, clean=False)
            if doc:
                parts.append(doc)
    for tok in tokenize.generate_tokens(io.StringIO(src).readline):
        if tok.type == tokenize.COMMENT:
            parts.append(tok.string)
    return '\n'.join(parts)


def all_stale():
    found = {}
    for doc in _docs():
        for ref in stale_references(doc.read_text(encoding='utf-8'), doc.parent):
            found.setdefault(str(doc.relative_to(ROOT)), []).append(ref)
    for src in sorted(PACKAGE.rglob('*.py')):
        if SKIP.intersection(src.relative_to(ROOT).parts):
            continue
        for ref in stale_references(source_text(src), src.parent, in_package=True):
            found.setdefault(str(src.relative_to(ROOT)), []).append(ref)
    return found


@pytest.mark.linter
def test_named_paths_exist():
    found = {(k, ref) for k, refs in all_stale().items() for ref in refs}
    stale = found - ALLOWED
    assert not stale, 'references to paths that do not exist:\n' + '\n'.join(
        f'{k}: {ref}' for k, ref in sorted(stale))


def test_extractor_catches_made_up_paths():
    docs = ROOT / 'docs'
    text = ('See [the maps](maps.md), [a lost note](lost.md#top), `docs/nowhere.md`, '
            '`theory/kernels.py`, `theory/kernel.py`, `yaw_predictor.theory.kernels`, '
            '`yaw_predictor.node`, `yaw_predictor.theory.kernels.eq28_delta`, '
            '`yaw_predictor.theory.kernels.no_such_kernel`, `maps_numba.py`, `spec.md`, '
            'out/demo/report/report.md, ~/ros2_ws/src, [web](https://ros.org/x.md).')
    assert sorted(stale_references(text, docs)) == sorted([
        'lost.md#top', 'docs/nowhere.md', 'theory/kernel.py', 'yaw_predictor.node',
        'yaw_predictor.theory.kernels.no_such_kernel', 'maps_numba.py', 'spec.md'])
    # In the package a path resolves from the source's folder and the folders above it.
    maps = PACKAGE / 'prediction' / 'maps'
    text = '# grid.py, maps/compiled.py, prediction/forecast.py, flight/nowhere.py'
    assert stale_references(text, maps, in_package=True) == ['flight/nowhere.py']
    assert stale_references('# analysis/dispersion.no_such_name', maps, in_package=True) == [
        'analysis/dispersion.no_such_name']


def test_sources_are_read_for_docstrings_and_comments(tmp_path):
    src = tmp_path / 'mod.py'
    src.write_text('"""Module: see docs/gone.md."""\n\n'
                   "OUT = 'docs/data_not_a_reference.md'\n\n\n"
                   'def f():\n    """Call yaw_predictor.theory.nowhere."""\n'
                   '    return 1   # as in theory/wkb.py and theory/lost.py\n',
                   encoding='utf-8')
    refs = stale_references(source_text(src), PACKAGE / 'theory', in_package=True)
    assert sorted(refs) == ['docs/gone.md', 'theory/lost.py', 'yaw_predictor.theory.nowhere']
