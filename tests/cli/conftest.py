"""The command-line tests' shared fixtures: `cli.main` called in this process."""

import pytest

from fdc_jax import cli


def _runner(monkeypatch, capsys):
    """`cli.main(argv)` in this process -> (exit code, stdout, stderr); the session's JAX settings stay."""
    monkeypatch.setattr(cli, "_setup_jax", lambda dtype: None)

    def run(*argv):
        capsys.readouterr()
        try:
            rc = cli.main([str(a) for a in argv])
        except SystemExit as exc:  # argparse
            rc = exc.code
        out, err = capsys.readouterr()
        return rc, out, err
    return run


@pytest.fixture
def main(monkeypatch, capsys):
    """`cli.main(argv)` in this process -> (exit code, stderr)."""
    run = _runner(monkeypatch, capsys)

    def rc_err(*argv):
        rc, _, err = run(*argv)
        return rc, err
    return rc_err


@pytest.fixture
def main_out(monkeypatch, capsys):
    """`cli.main(argv)` in this process -> (exit code, stdout, stderr)."""
    return _runner(monkeypatch, capsys)
