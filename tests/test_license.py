"""The LICENSE file is the licence pyproject.toml declares (BSD-3-Clause)."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# What tells the SPDX licences of the BSD family apart: each clause's opening words; the
# advertising clause of BSD-4-Clause must be absent.
CLAUSES = {"BSD-3-Clause": (
    "Redistributions of source code must retain the above copyright notice",
    "Redistributions in binary form must reproduce the above copyright notice",
    "Neither the name of the copyright holder nor the names of its contributors may be used "
    "to endorse or promote products derived from this software without specific prior "
    "written permission")}


def words(text: str) -> str:
    """The text with every run of white space one space."""
    return re.sub(r"\s+", " ", text).strip()


def declared_license() -> str:
    """pyproject.toml's `license = { text = "..." }` (a regex: tomllib is not in Python 3.10)."""
    pyproject = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    (found,) = re.findall(r'^license\s*=\s*\{\s*text\s*=\s*"([^"]+)"\s*\}\s*$', pyproject,
                          re.MULTILINE)
    return found


def test_license_file_matches_pyproject():
    declared = declared_license()
    assert declared == "BSD-3-Clause"
    text = words((ROOT / "LICENSE").read_text(encoding="utf-8"))
    assert text.startswith("BSD 3-Clause License Copyright (c) 2026, the hapc-drake developers")
    for clause in CLAUSES[declared]:
        assert clause in text, clause
    assert "advertising materials" not in text  # not BSD-4-Clause
    assert 'PROVIDED BY THE COPYRIGHT HOLDERS AND CONTRIBUTORS "AS IS"' in text
