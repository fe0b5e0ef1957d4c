"""Code fingerprints: a stage reruns when its own code or its own artifact layout changes, not another's."""

import shutil

import nssm.provenance as provenance

from conftest import REPO


def _copy_package(tmp_path, monkeypatch):
    """A copy of the package and three stage scripts whose files the tests can edit."""
    pkg = tmp_path / "nssm"
    shutil.copytree(REPO / "nssm", pkg, ignore=shutil.ignore_patterns("__pycache__"))
    stages = tmp_path / "stages"
    stages.mkdir()
    for stage in ("align", "intake", "cone-selection"):
        shutil.copy(REPO / "stages" / f"{stage}.py", stages / f"{stage}.py")
    monkeypatch.setattr(provenance, "PACKAGE_DIR", pkg)
    provenance._cached_fingerprint.cache_clear()
    return pkg, stages


def _fingerprints(stages):
    provenance._cached_fingerprint.cache_clear()
    return {s: provenance.code_fingerprint(stages / f"{s}.py") for s in ("align", "intake", "cone-selection")}


def test_a_layout_edit_reruns_only_its_stage(tmp_path, monkeypatch):
    pkg, stages = _copy_package(tmp_path, monkeypatch)
    own = pkg / "stages" / "align.py"
    assert own in provenance.dependency_files(stages / "align.py")
    # a stage reads other stages' layouts at run time (nssm.layout.layout_of): not a code dependency
    assert not any(p.parent == pkg / "stages" and p.name not in ("intake.py", "__init__.py")
                   for p in provenance.dependency_files(stages / "intake.py"))
    before = _fingerprints(stages)
    text = own.read_text()
    assert '"One per pair. Rotation of B' in text
    own.write_text(text.replace('"One per pair. Rotation of B', '"One per pair (edited). Rotation of B'))
    after = _fingerprints(stages)
    assert after["align"] != before["align"] and after["intake"] == before["intake"]


def test_shared_layout_code_and_imported_modules_rerun_every_importer(tmp_path, monkeypatch):
    pkg, stages = _copy_package(tmp_path, monkeypatch)
    before = _fingerprints(stages)
    shared = pkg / "layout.py"
    shared.write_text(shared.read_text() + "\n\nSHARED_CONSTANT = 1\n")
    after = _fingerprints(stages)
    assert after["align"] != before["align"] and after["intake"] != before["intake"]
    cones = pkg / "param" / "cones.py"  # cone-selection's, not intake's
    cones.write_text(cones.read_text() + "\n# edited\n")
    final = _fingerprints(stages)
    assert final["cone-selection"] != after["cone-selection"] and final["intake"] == after["intake"]


def test_an_import_added_to_a_module_is_followed(tmp_path, monkeypatch):
    # the parsed imports are cached per file (mtime, size): an edit must still be seen
    pkg, stages = _copy_package(tmp_path, monkeypatch)
    cones = pkg / "param" / "cones.py"
    assert cones not in provenance.dependency_files(stages / "intake.py")
    before = _fingerprints(stages)
    intake = pkg / "data" / "intake.py"
    intake.write_text(intake.read_text() + "\n\ndef _later():\n    from nssm.param import cones  # noqa\n")
    assert cones in provenance.dependency_files(stages / "intake.py")
    after = _fingerprints(stages)
    assert after["intake"] != before["intake"] and after["align"] == before["align"]
