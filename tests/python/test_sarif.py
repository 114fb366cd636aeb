"""`islc check --format sarif` validated against the OASIS SARIF 2.1.0 schema (vendored in
tests/fixtures/sarif/), with the regions checked against the file's text."""

import json
import subprocess

import jsonschema
import pytest

from conftest import ISLC, REPO

SCHEMA = json.loads((REPO / "tests" / "fixtures" / "sarif" / "sarif-schema-2.1.0.json").read_text(encoding="utf-8"))


def sarif(*args, cwd=REPO):
    p = subprocess.run([ISLC, "check", "--format", "sarif", *map(str, args)], cwd=cwd, capture_output=True, text=True)
    log = json.loads(p.stdout)
    jsonschema.Draft4Validator(SCHEMA, format_checker=jsonschema.Draft4Validator.FORMAT_CHECKER).validate(log)
    return p.returncode, log


def test_schema_is_the_oasis_one_and_rejects_a_broken_log():
    assert SCHEMA["title"].startswith("Static Analysis Results Format (SARIF) Version 2.1.0")
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.Draft4Validator(SCHEMA).validate({"version": "2.1.0", "runs": [{"results": []}]})


def test_clean_examples_give_a_valid_log_with_no_results():
    code, log = sarif(*sorted((REPO / "examples").glob("*.isl")))
    assert code == 0
    (run,) = log["runs"]
    assert run["results"] == []
    # A warning: the sampling fixture's 0.42 m sweep is most of B's safety distance (W0108,
    # docs/src/language/lints.md).
    code, log = sarif(REPO / "tests" / "ui" / "check" / "ok_lint_sampling.isl")
    assert code == 0
    (run,) = log["runs"]
    (w,) = run["results"]
    assert w["ruleId"] == "W0108" and w["level"] == "warning", w
    assert w["locations"][0]["physicalLocation"]["artifactLocation"]["uri"].endswith("ok_lint_sampling.isl"), w
    driver = run["tool"]["driver"]
    assert driver["name"] == "islc"
    ids = [r["id"] for r in driver["rules"]]
    assert "E0201" in ids and "E0203" in ids and any(i.startswith("W") for i in ids)
    assert run["originalUriBaseIds"]["%SRCROOT%"]["uri"] == REPO.as_uri() + "/"


def test_errors_and_warnings_with_unicode_columns_related_locations_and_stdlib(tmp_path):
    example = (REPO / "examples" / "t_intersection.isl").read_text(encoding="utf-8")
    line = "    spec ◇ exit1 ∧ □ (stem_northbound ∨ west_arm_westbound ∨ crossing) ∧ □ ¬conflict(higher);"
    assert line in example
    bad = example.replace(line, line.replace("crossing)", "crosing)"))
    d = tmp_path / "dir with space"
    d.mkdir()
    (d / "t.isl").write_text(bad, encoding="utf-8")
    # A name defined twice has a secondary label (the first definition).
    (d / "twice.isl").write_text("const k = 1 m;\nconst k = 2 m;\n", encoding="utf-8")
    code, log = sarif("dir with space/t.isl", "dir with space/twice.isl", cwd=tmp_path)
    assert code == 1
    run = log["runs"][0]
    results = run["results"]
    rules = run["tool"]["driver"]["rules"]
    for r in results:
        assert rules[r["ruleIndex"]]["id"] == r["ruleId"]
        assert r["level"] in ("error", "warning")
    unknown = next(r for r in results if "crosing" in r["message"]["text"])
    assert unknown["level"] == "error" and unknown["ruleId"].startswith("E02")
    assert "help: did you mean `crossing`?" in unknown["message"]["text"]
    loc = unknown["locations"][0]["physicalLocation"]
    assert loc["artifactLocation"] == {"uri": "dir%20with%20space/t.isl", "uriBaseId": "%SRCROOT%"}
    line_no = loc["region"]["startLine"]
    line = bad.split("\n")[line_no - 1]
    # Columns count characters (columnKind unicodeCodePoints), 1-based, end exclusive.
    assert run["columnKind"] == "unicodeCodePoints"
    col = loc["region"]["startColumn"]
    assert line[col - 1 : loc["region"]["endColumn"] - 1] == "crosing"
    twice = next(r for r in results if r["ruleId"] == "E0202")
    rel = twice["relatedLocations"][0]["physicalLocation"]
    assert rel["artifactLocation"]["uri"] == "dir%20with%20space/twice.isl"
    assert rel["region"]["startLine"] == 1 and twice["locations"][0]["physicalLocation"]["region"]["startLine"] == 2
    stdlib = [
        x["physicalLocation"]["artifactLocation"]
        for r in results
        for x in r.get("relatedLocations", [])
        if x["physicalLocation"]["artifactLocation"].get("uriBaseId") == "ISLC_STDLIB"
    ]
    for a in stdlib:
        assert (REPO / "stdlib" / a["uri"]).is_file(), a


def test_missing_file_is_a_usage_error_and_still_a_valid_log(tmp_path):
    code, log = sarif(tmp_path / "missing.isl")
    assert code == 2
    assert log["runs"][0]["results"] == []
