"""The grasp-template data file (grav_design/grasp/feix_templates.json): shipped in the package,
read through importlib.resources, every record checked, and a bad file refused with one
sentence that names the record and the field."""

from __future__ import annotations

import json
from importlib import resources

import pytest

from grav_design.errors import GravError
from grav_design.grasp.template_file import DATA_FILE, FIELDS, read_template_records
from grav_design.grasp.templates import DIP_PIP_RATIO, TEMPLATES
from grav_design.hand.names import FINGERS


def _packaged() -> dict:
    return json.loads(resources.files("grav_design.grasp").joinpath(DATA_FILE).read_text(encoding="utf-8"))


def test_the_packaged_file_holds_the_33_feix_types_in_order():
    doc = _packaged()
    numbers = [r["feix_number"] for r in doc["templates"]]
    assert numbers == list(range(1, 34))
    assert [r["name"] for r in doc["templates"]] == list(TEMPLATES)
    assert set(doc["references"]) >= {"R37", "R27", "R28"}


def test_every_template_is_its_record():
    """Each GraspTemplate carries exactly its record's values (size_mm and citations as tuples)."""
    for rec in _packaged()["templates"]:
        t = TEMPLATES[rec["name"]]
        for k in FIELDS:
            got = getattr(t, k)
            want = tuple(rec[k]) if k in ("size_mm", "citations") else rec[k]
            assert (dict(got) if k == "roles" else got) == want, (rec["name"], k)


def test_coupled_distal_joints_cite_the_coupling():
    """A record whose finger DIP flexion is 2/3 of its PIP cites R27 and R28; every record cites Feix [R37]."""
    for rec in _packaged()["templates"]:
        assert "R37" in rec["citations"], rec["name"]
        for table in (rec["open_deg"], rec["closed_deg"], rec["rest_deg"]):
            for f in FINGERS[1:]:
                pip = table.get(f"{f}_PIP:flexion", 0.0)
                if pip and abs(table.get(f"{f}_DIP:flexion", 0.0) - DIP_PIP_RATIO * pip) < 1e-12:
                    assert {"R27", "R28"} <= set(rec["citations"]), rec["name"]


def _broken(change) -> str:
    doc = _packaged()
    change(doc)
    return json.dumps(doc)


@pytest.mark.parametrize(
    "change, words",
    [
        (lambda d: d["templates"][2].pop("size_mm"), ["record 3 (medium_wrap)", "size_mm"]),
        (lambda d: d["templates"][0]["open_deg"].update({"index_MCP:flex": 1.0}), ["record 1", "index_MCP:flex"]),
        (lambda d: d["templates"][4].update(kind="squeeze"), ["record 5", "kind", "squeeze"]),
        (lambda d: d["templates"][5]["roles"].update(thumb="helping"), ["record 6", "thumb", "helping"]),
        (lambda d: d["templates"][1].update(size_mm=[40, 10]), ["record 2", "size_mm"]),
        (lambda d: d["templates"][1].update(colour="red"), ["record 2", "colour"]),
        (lambda d: d["templates"][7].update(citations=["R99"]), ["record 8", "citations"]),
        (lambda d: d["templates"][9].update(name=d["templates"][0]["name"]), ["record 10", "large_diameter"]),
        (lambda d: d["templates"][3]["closed_deg"].update({"thumb_IP:flexion": "80"}), ["record 4", "thumb_IP"]),
        (lambda d: d.pop("references"), ["references"]),
    ],
)
def test_a_bad_file_is_refused_with_one_sentence(change, words):
    with pytest.raises(GravError) as e:
        read_template_records(_broken(change), source="bad.json")
    msg = str(e.value)
    assert msg.endswith(".") and "\n" not in msg and "bad.json" in msg, msg
    for w in words:
        assert w in msg, msg


def test_text_that_is_not_json_is_refused():
    with pytest.raises(GravError, match=r"bad\.json is not valid JSON \(line 1"):
        read_template_records("{templates: [", source="bad.json")


def test_the_unchanged_file_reads_back_the_same_records():
    assert read_template_records(json.dumps(_packaged())) == read_template_records()
