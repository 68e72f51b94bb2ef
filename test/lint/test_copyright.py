# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""Every Python source file carries the licence header (ament_copyright is not on PyPI)."""

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SKIP = {'.venv', 'build', 'install', 'log', '.git'}


def _sources():
    for p in sorted(ROOT.rglob('*.py')):
        if not SKIP.intersection(p.relative_to(ROOT).parts):
            yield p


@pytest.mark.copyright
@pytest.mark.linter
def test_copyright_headers():
    missing = []
    for p in _sources():
        if p.stat().st_size == 0:
            continue  # empty package markers such as __init__.py
        head = p.read_text(encoding='utf-8').splitlines()[:3]
        if not (any(line.startswith('# Copyright ') for line in head)
                and any('SPDX-License-Identifier: Apache-2.0' in line for line in head)):
            missing.append(str(p.relative_to(ROOT)))
    assert not missing, 'missing licence header: ' + ', '.join(missing)


def test_license_file():
    assert 'Apache License' in (ROOT / 'LICENSE').read_text(encoding='utf-8')
