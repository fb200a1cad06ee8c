"""The code version recorded with every run: the kinematics version and the git commit."""

from __future__ import annotations

import functools
import os
import subprocess
from pathlib import Path

import kinematics

_ROOT = Path(__file__).resolve().parents[2]


@functools.cache
def code_version() -> str:
    """``"kinematics 0.1.0+g<commit>"``; the commit comes from ``UJIWEB_GIT_COMMIT`` (set when
    an image is built) or from the checkout, and is left out when neither is available."""
    commit = os.environ.get("UJIWEB_GIT_COMMIT", "").strip() or _git_commit()
    version = f"kinematics {kinematics.__version__}"
    return f"{version}+g{commit[:12]}" if commit else version


def _git_commit() -> str:
    try:
        out = subprocess.run(
            ["git", "-C", str(_ROOT), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            check=True,
        )
    except (OSError, subprocess.SubprocessError):
        return ""
    return out.stdout.strip()
