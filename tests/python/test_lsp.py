"""`islc lsp` driven end to end by a real LSP client (pytest-lsp, on pygls/lsprotocol), which
also checks the results against the capabilities of the client it imitates (VS Code's;
a violation is an error, see pytest.ini).
"""

import asyncio
import pathlib
import subprocess

import pytest
import pytest_lsp
from lsprotocol import types as t
from pytest_lsp import ClientServerConfig, LanguageClient, client_capabilities

from conftest import ISLC, REPO

EXAMPLE = (REPO / "examples" / "t_intersection.isl").read_text(encoding="utf-8")
BAD_LINE = "    spec ◇ exit1 ∧ □ (stem_northbound ∨ west_arm_westbound ∨ crossing) ∧ □ ¬conflict(higher);"


@pytest_lsp.fixture(config=ClientServerConfig(server_command=[ISLC, "lsp"]))
async def client(lsp_client: LanguageClient):
    caps = client_capabilities("visual-studio-code")
    result = await lsp_client.initialize_session(t.InitializeParams(capabilities=caps))
    lsp_client.server_result = result
    yield
    await lsp_client.shutdown_session()


async def published(client: LanguageClient) -> None:
    """The next publishDiagnostics (a server that never sends one fails the test, not hangs it)."""
    await asyncio.wait_for(client.wait_for_notification(t.TEXT_DOCUMENT_PUBLISH_DIAGNOSTICS), timeout=20)


def utf16_col(line: str, needle: str, delta: int = 0) -> int:
    """The UTF-16 column of `needle` in `line` (plus `delta` characters)."""
    k = line.index(needle) + delta
    return len(line[:k].encode("utf-16-le")) // 2


def find(text: str, needle: str, delta: int = 0) -> t.Position:
    for i, line in enumerate(text.split("\n")):
        if needle in line:
            return t.Position(line=i, character=utf16_col(line, needle, delta))
    raise AssertionError(f"{needle!r} not in the text")


async def open_doc(client: LanguageClient, path: pathlib.Path, text: str) -> str:
    uri = path.as_uri()
    client.text_document_did_open(
        t.DidOpenTextDocumentParams(text_document=t.TextDocumentItem(uri=uri, language_id="isl", version=1, text=text))
    )
    await published(client)
    return uri


async def change(client: LanguageClient, uri: str, version: int, changes) -> None:
    client.text_document_did_change(
        t.DidChangeTextDocumentParams(
            text_document=t.VersionedTextDocumentIdentifier(uri=uri, version=version), content_changes=changes
        )
    )
    await published(client)


def apply(text: str, start: t.Position, end: t.Position, new: str) -> str:
    """What an editor does with a ranged change (UTF-16 columns)."""
    lines = text.split("\n")

    def offset(p: t.Position) -> int:
        before = sum(len(l) + 1 for l in lines[: p.line])
        units = lines[p.line].encode("utf-16-le")[: 2 * p.character].decode("utf-16-le")
        return before + len(units)

    return text[: offset(start)] + new + text[offset(end) :]


@pytest.mark.asyncio
async def test_capabilities_offer_incremental_sync(client: LanguageClient):
    caps = client.server_result.capabilities
    assert caps.text_document_sync.change == t.TextDocumentSyncKind.Incremental
    assert caps.hover_provider and caps.definition_provider and caps.document_formatting_provider
    assert caps.completion_provider is not None
    assert caps.position_encoding in (None, t.PositionEncodingKind.Utf16)


@pytest.mark.asyncio
async def test_diagnostics_follow_open_and_incremental_changes_in_utf16(client: LanguageClient, tmp_path):
    text = EXAMPLE.replace(BAD_LINE, BAD_LINE.replace("crossing)", "crosing)"))
    uri = await open_doc(client, tmp_path / "t.isl", text)
    (d,) = client.diagnostics[uri]
    bad = find(text, "crosing)")
    # ◇ ∧ □ ∨ ∨ are one UTF-16 unit each (three bytes in UTF-8): column 61, not 71.
    assert bad.character == 61
    assert d.range.start == bad and d.range.end == t.Position(line=bad.line, character=bad.character + 7)
    assert d.severity == t.DiagnosticSeverity.Error and d.code.startswith("E02") and d.source == "islc"
    assert "crossing" in d.message

    # Fix the typo with a ranged change: insert one `s` after `cro`.
    at = t.Position(line=bad.line, character=bad.character + 3)
    await change(client, uri, 2, [t.TextDocumentContentChangePartial(range=t.Range(start=at, end=at), text="s")])
    assert list(client.diagnostics[uri]) == []
    text = apply(text, at, at, "s")
    assert text == EXAMPLE

    # Two ranged changes in one notification, past astral and BMP operators: `𝐔` is two UTF-16
    # units, so the second change's column counts it twice.
    line = text.split("\n")[bad.line]
    end = t.Position(line=bad.line, character=len(line.encode("utf-16-le")) // 2)
    c1 = t.TextDocumentContentChangePartial(range=t.Range(start=end, end=end), text=" // 𝐔 ≤")
    after = t.Position(line=bad.line, character=end.character + len(" // 𝐔 ≤".encode("utf-16-le")) // 2)
    assert after.character == end.character + 8  # 7 characters, 8 UTF-16 units
    c2 = t.TextDocumentContentChangePartial(range=t.Range(start=after, end=after), text=" nowhere")
    await change(client, uri, 3, [c1, c2])
    text = apply(apply(text, end, end, " // 𝐔 ≤"), after, after, " nowhere")
    assert list(client.diagnostics[uri]) == []  # all of it is a comment

    # A C-style operator after the Unicode ones: E0104 at its UTF-16 position.
    amp = find(text, "∧ □ ¬conflict(higher)")
    await change(
        client, uri, 4, [t.TextDocumentContentChangePartial(range=t.Range(start=amp, end=t.Position(line=amp.line, character=amp.character + 1)), text="&&")]
    )
    text = apply(text, amp, t.Position(line=amp.line, character=amp.character + 1), "&&")
    codes = {(x.code, x.range.start.line, x.range.start.character) for x in client.diagnostics[uri]}
    assert ("E0104", amp.line, amp.character) in codes, codes

    # The server's text is the client's: formatting it gives what `islc fmt` gives the same text.
    fixed = apply(text, amp, t.Position(line=amp.line, character=amp.character + 2), "∧")
    await change(
        client, uri, 5, [t.TextDocumentContentChangePartial(range=t.Range(start=amp, end=t.Position(line=amp.line, character=amp.character + 2)), text="∧")]
    )
    assert list(client.diagnostics[uri]) == []
    edits = await client.text_document_formatting_async(
        t.DocumentFormattingParams(text_document=t.TextDocumentIdentifier(uri=uri), options=t.FormattingOptions(tab_size=4, insert_spaces=True))
    )
    (tmp_path / "client.isl").write_text(fixed, encoding="utf-8")
    subprocess.run([ISLC, "fmt", str(tmp_path / "client.isl")], check=True, capture_output=True)
    want = (tmp_path / "client.isl").read_text(encoding="utf-8")
    assert want != fixed, "the trailing comment is re-laid by islc fmt"
    assert len(edits) == 1 and edits[0].new_text == want
    assert edits[0].range.start == t.Position(line=0, character=0)


@pytest.mark.asyncio
async def test_hover_definition_into_the_stdlib_and_completion(client: LanguageClient, tmp_path):
    uri = await open_doc(client, tmp_path / "t.isl", EXAMPLE)
    assert list(client.diagnostics[uri]) == []
    doc = t.TextDocumentIdentifier(uri=uri)

    # Hover on a state variable: kind, model, dimension and unit, in markdown.
    h = await client.text_document_hover_async(t.HoverParams(text_document=doc, position=find(EXAMPLE, "set west_arm = x", 15)))
    assert h is not None and h.contents.kind == t.MarkupKind.Markdown
    assert "**state variable** `x` of model `bicycle5d`" in h.contents.value
    assert "unit `m`" in h.contents.value

    # Hover past Unicode operators (UTF-16 column 45 is inside `west_arm_westbound`).
    p = find(EXAMPLE, BAD_LINE.strip())
    h = await client.text_document_hover_async(t.HoverParams(text_document=doc, position=t.Position(line=p.line, character=45)))
    assert "**set** `west_arm_westbound`" in h.contents.value

    # Definition of the model goes into a materialized copy of the stdlib module.
    loc = await client.text_document_definition_async(
        t.DefinitionParams(text_document=doc, position=find(EXAMPLE, "vehicle V1: bicycle5d", 13))
    )
    loc = loc[0] if isinstance(loc, list) else loc
    assert loc.uri.startswith("file://") and loc.uri.endswith("/models/bicycle5d.isl")
    copy = pathlib.Path(loc.uri[len("file://") :]).read_text(encoding="utf-8")
    assert copy == (REPO / "stdlib" / "models" / "bicycle5d.isl").read_text(encoding="utf-8")
    assert copy.split("\n")[loc.range.start.line][loc.range.start.character :].startswith("bicycle5d")

    # Completion in a vehicle's spec: its sets and its model's states, no set parameters.
    items = await client.text_document_completion_async(
        t.CompletionParams(text_document=doc, position=t.Position(line=p.line, character=10))
    )
    labels = {i.label for i in (items.items if hasattr(items, "items") else items)}
    assert {"crossing", "V3", "theta", "always"} <= labels
    assert "dir" not in labels


@pytest.mark.asyncio
async def test_diagnostics_in_a_loaded_file_at_their_real_position(client: LanguageClient, tmp_path):
    lanes = tmp_path / "lanes.isl"
    lanes.write_text("// lanes\n\nset lane = x in [0, 1] m and y in [0, 1] s;\n", encoding="utf-8")
    main = tmp_path / "main.isl"
    text = EXAMPLE.replace("use std::models::bicycle5d;", 'use std::models::bicycle5d;\nuse "lanes.isl";')
    uri = await open_doc(client, main, text)
    lanes_uri = lanes.as_uri()
    # The loaded file's diagnostic is published to that file, at its real place (line 2, `[0, 1] s`
    # against `y`, a length), not at 0:0.
    if lanes_uri not in client.diagnostics:
        await published(client)
    theirs = client.diagnostics[lanes_uri]
    assert theirs, client.diagnostics
    assert all(d.range.start.line == 2 for d in theirs), theirs
    assert any(d.code == "E0203" for d in theirs), theirs
    # In the document it is shown at the `use` that loads the file, pointing at the real place.
    mine = client.diagnostics[uri]
    use = find(text, '"lanes.isl"')
    assert mine and all(d.range.start == use for d in mine), mine
    assert any(r.location.uri == lanes_uri and r.location.range.start.line == 2 for d in mine for r in d.related_information or [])
    assert "lanes.isl:3:" in mine[0].message

    # Fixing the loaded file (on disk) and re-checking the document clears both.
    lanes.write_text("// lanes\n\nset lane = x in [0, 1] m and y in [0, 1] m;\n", encoding="utf-8")
    client.text_document_did_save(t.DidSaveTextDocumentParams(text_document=t.TextDocumentIdentifier(uri=uri)))
    await published(client)
    for _ in range(3):
        if list(client.diagnostics.get(lanes_uri, [0])) == [] and list(client.diagnostics[uri]) == []:
            break
        await published(client)
    assert list(client.diagnostics[uri]) == []
    assert list(client.diagnostics[lanes_uri]) == []
