"""Release hygiene: the version, its CHANGELOG entry and the artifact formats agree."""

from __future__ import annotations

import re
import subprocess
import sys
import tomllib
from pathlib import Path

import yaml

import pinstt
from pinstt.files.artifacts import FORMAT_VERSIONS

ROOT = Path(__file__).resolve().parents[1]


def _changelog_formats(version: str) -> dict[str, int]:
    """The format table of ``version``'s section in CHANGELOG.md (kind -> format)."""
    text = (ROOT / "CHANGELOG.md").read_text()
    sections = re.split(r"^## ", text, flags=re.M)
    (section,) = [s for s in sections if s.splitlines()[0].strip() == version]
    rows = re.findall(r"^\| (\w+) \| [^|]+ \| (\d+) \|$", section, flags=re.M)
    return {kind: int(number) for kind, number in rows}


def test_the_changelog_lists_this_versions_artifact_formats():
    """A format bumped in code without a CHANGELOG entry for the version fails here."""
    assert _changelog_formats(pinstt.__version__) == FORMAT_VERSIONS


def test_the_newest_changelog_entry_is_this_version():
    text = (ROOT / "CHANGELOG.md").read_text()
    first = re.search(r"^## (\S+)", text, flags=re.M).group(1)
    assert first == pinstt.__version__


def test_version_prints_the_formats_it_reads():
    out = subprocess.run([sys.executable, "-m", "pinstt.commands.cli", "--version"], check=True,
                         capture_output=True, text=True).stdout
    assert out.splitlines()[0] == f"pinstt {pinstt.__version__}"
    for kind, number in FORMAT_VERSIONS.items():
        assert f"{kind} {number}" in out


def test_citation_and_license_ship_with_the_metadata():
    citation = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert citation["version"] == pinstt.__version__
    assert citation["preferred-citation"]["title"].startswith("Learning Spatiotemporal Tubes")
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert project["license"] == "MIT" and "LICENSE" in project["license-files"]
    assert "MIT License" in (ROOT / "LICENSE").read_text()
    assert project["requires-python"] and project["classifiers"] and project["authors"]


def test_the_package_metadata_names_real_classifiers_and_the_citations_urls():
    from trove_classifiers import classifiers

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert [c for c in project["classifiers"] if c not in classifiers] == []
    urls = project["urls"]
    assert {"Homepage", "Documentation", "Repository", "Issues", "Changelog"} <= set(urls)
    citation = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert urls["Repository"] == citation["repository-code"]
    assert urls["Documentation"] == citation["url"]
    assert urls["Changelog"].endswith("/CHANGELOG.md") and urls["Issues"].endswith("/issues")


def test_every_public_name_is_documented_and_importing_pinstt_stays_light():
    """pinstt.__all__ is the API page's list; ``import pinstt`` loads no numpy or onnxruntime."""
    api = (ROOT / "docs" / "api.md").read_text()
    for name in pinstt.__all__:
        if name != "__version__":
            assert f"pinstt.{name}" in api, name
            assert getattr(pinstt, name) is not None
    code = ("import sys, pinstt; heavy = [m for m in ('numpy', 'onnxruntime', 'torch', "
            "'matplotlib', 'snakemake') if m in sys.modules]; print(heavy)")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                         text=True).stdout.strip()
    assert out == "[]"
