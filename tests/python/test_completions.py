"""`islc completions` scripts run by the shells that load them, and `islc man` read by man."""

import shutil
import subprocess

import pytest

from conftest import ISLC


def script(shell: str) -> str:
    return subprocess.run([ISLC, "completions", shell], check=True, capture_output=True, text=True).stdout


def bash_complete(words: list[str]) -> list[str]:
    """COMPREPLY of the generated bash completion for the command line `words` (cursor on the last)."""
    prog = script("bash") + "\n" + (
        f"COMP_WORDS=({' '.join(repr(w) for w in words)}); COMP_CWORD={len(words) - 1}; "
        f"COMP_LINE={' '.join(words)!r}; COMP_POINT=${{#COMP_LINE}}; "
        '_islc islc "${COMP_WORDS[COMP_CWORD]}" "${COMP_WORDS[COMP_CWORD-1]}"; printf "%s\\n" "${COMPREPLY[@]}"'
    )
    out = subprocess.run(["bash", "-c", prog], check=True, capture_output=True, text=True).stdout
    return [w for w in out.split("\n") if w]


def test_bash_completes_subcommands_and_check_formats():
    assert {"check", "completions"} <= set(bash_complete(["islc", "c"]))
    assert "verify" not in bash_complete(["islc", "c"])
    assert set(bash_complete(["islc", "check", "--format", ""])) >= {"human", "json", "short", "github", "sarif"}


@pytest.mark.parametrize("shell,check", [("zsh", ["zsh", "-n"]), ("fish", ["fish", "--no-execute"])])
def test_other_shells_parse_their_script(tmp_path, shell, check):
    text = script(shell)
    assert "check" in text and "sarif" in text
    if shutil.which(check[0]) is None:
        pytest.skip(f"{check[0]} is not installed")
    f = tmp_path / f"islc.{shell}"
    f.write_text(text)
    subprocess.run([*check, str(f)], check=True)


def test_man_page_renders():
    page = subprocess.run([ISLC, "man"], check=True, capture_output=True, text=True).stdout
    assert page.startswith(".ie") or page.startswith(".TH")
    assert ".SH SUBCOMMANDS" in page and "completions" in page
    if shutil.which("man") is None:
        pytest.skip("man is not installed")
    out = subprocess.run(["man", "-l", "-"], input=page, capture_output=True, text=True, env={"MANPAGER": "cat", "PATH": "/usr/bin:/bin"})
    assert out.returncode == 0 and "islc" in out.stdout
