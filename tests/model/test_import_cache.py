"""Imported .osim models are cached per file content (and importer version) in a user cache dir."""

from __future__ import annotations

import shutil

from _model_refs import OSIM

from pipeline.model import load_model


def test_second_load_reuses_the_import_and_a_changed_file_does_not(tmp_path, monkeypatch):
    monkeypatch.setenv("UNLOADER_CACHE_DIR", str(tmp_path / "cache"))
    osim = tmp_path / "model.osim"
    shutil.copy(OSIM["subject01"], osim)
    first = load_model(osim, brace=False, geometry=False).urdf_path
    stamp = first.stat().st_mtime_ns
    second = load_model(osim, brace=False, geometry=False).urdf_path
    assert second == first and second.stat().st_mtime_ns == stamp  # not re-imported
    assert first.parent.parent == tmp_path / "cache"
    osim.write_text(osim.read_text().replace("<mass>", "<mass> ", 1))  # new content
    third = load_model(osim, brace=False, geometry=False).urdf_path
    assert third.parent != first.parent
    assert not [p for p in (tmp_path / "cache").iterdir() if p.name.startswith(".")]  # no staging left
