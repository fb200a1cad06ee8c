"""The per-session zip bundle: model, motions, markers, angle tables, QC report, metadata."""

from __future__ import annotations


def build(user, run):
    raise NotImplementedError
