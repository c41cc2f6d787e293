"""What every test of a refused or failed command checks: one line, no traceback."""

from __future__ import annotations


def one_line_error(result, *fragments: str, code: int = 2, quiet_stdout: bool = False
                   ) -> str:
    """A click ``result`` that exited with ``code`` (2: bad input, 1: not converged) with
    exactly one stderr line ``mountopt: error: ...`` naming every fragment, and no
    traceback anywhere (``quiet_stdout``: nothing on stdout either); the line."""
    err = result.stderr.strip()
    assert result.exit_code == code, (result.exit_code, result.output, result.stderr)
    assert "Traceback" not in result.output + result.stderr
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("mountopt: error: "), err
    if quiet_stdout:
        assert result.stdout == ""
    for fragment in fragments:
        assert fragment in err, f"{fragment!r} not in {err!r}"
    return err
