# Copyright 2026 The yaw_predictor authors
# SPDX-License-Identifier: Apache-2.0
"""The CLI's contract for bad input, checked in one place: exit 2, one line, nothing written."""

from pathlib import Path

from yaw_predictor.apps import cli


def snapshot(root):
    """Return every path under root with its bytes: what a refused command must not touch."""
    return {str(p.relative_to(root)): (p.is_dir(), p.read_bytes() if p.is_file() else None)
            for p in sorted(Path(root).rglob('*'))}


def assert_refused(argv, capsys, tree, words):
    """Run the CLI on argv; assert exit 2, one stderr line naming `words`, the tree unchanged."""
    before = snapshot(tree)
    status = cli.main(argv)
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert status == 2, err
    assert len(lines) == 1, err
    assert lines[0].startswith('yaw-predictor: error: '), err
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert snapshot(tree) == before
