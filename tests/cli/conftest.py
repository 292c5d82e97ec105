"""The command-line tests' shared fixture: `cli.main` called in this process."""

import pytest

from fdc_jax import cli


@pytest.fixture
def main(monkeypatch, capsys):
    """`cli.main(argv)` in this process -> (exit code, stderr); the session's JAX settings stay."""
    monkeypatch.setattr(cli, "_setup_jax", lambda dtype: None)

    def run(*argv):
        capsys.readouterr()
        try:
            rc = cli.main([str(a) for a in argv])
        except SystemExit as exc:  # argparse
            rc = exc.code
        return rc, capsys.readouterr().err
    return run
