"""Every number of a certificate is labelled proven, measured (how) or declared."""

from __future__ import annotations

import json

from pinstt.certify.labels import CATCH_ALL, LABELS, label_of, number_paths
from pinstt.commands.cli import main


def test_every_number_of_a_point_mass_certificate_has_an_explicit_label(case_copy, tmp_path) -> None:
    yml = case_copy("stlfrag-2")
    assert main(["sample", "--case", str(yml), "-o", str(tmp_path / "c.npz")]) == 0
    assert main(["train", "--case", str(yml), "--collocation", str(tmp_path / "c.npz"),
                 "-o", str(tmp_path / "tube.npz"), "--quiet"]) == 0
    assert main(["verify", "--case", str(yml), "--tube", str(tmp_path / "tube.npz"),
                 "-o", str(tmp_path / "cert.json"), "--quiet"]) == 0
    cert = json.loads((tmp_path / "cert.json").read_text())
    assert cert["labels"] == dict(LABELS)
    generic = set(dict(CATCH_ALL).values())
    paths = list(number_paths({k: v for k, v in cert.items() if k != "labels"}))
    assert len(paths) > 100
    unlabelled = [p for p in paths if label_of(p) is None or label_of(p) in generic]
    assert unlabelled == []
    kinds = {label_of(p).split(":")[0] for p in paths}
    assert {"proven", "measured", "declared"} <= kinds


def test_labels_name_their_kind() -> None:
    for pattern, label in LABELS:
        assert label.split(":")[0] in ("proven", "measured", "declared", "proven or declared"), (
            pattern, label)
