"""The CLI's one error handler: the user's mistakes are one line, bugs keep their traceback."""

import argparse

import pytest

from poem import cli
from poem.errors import UserError


def _args(func):
    return argparse.Namespace(command="demo", func=func)


def test_a_user_error_is_one_line_and_exit_status_2(capsys):
    def func(args):
        raise UserError("league.n_matches: expected an integer, got 'x'")

    assert cli.run_command(_args(func)) == 2
    err = capsys.readouterr().err
    assert err == "poem demo: error: league.n_matches: expected an integer, got 'x'\n"


def test_any_other_exception_propagates_with_its_traceback():
    def func(args):
        raise ValueError("an internal shape mismatch")

    with pytest.raises(ValueError, match="internal shape mismatch"):
        cli.run_command(_args(func))
    with pytest.raises(ImportError):
        cli.run_command(_args(lambda a: __import__("poem_no_such_module")))


def test_ctrl_c_exits_130(capsys):
    def func(args):
        raise KeyboardInterrupt

    assert cli.run_command(_args(func)) == 130
    assert "interrupted" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv",
    [
        ["evaluate", "{tmp}/no-such-run"],
        ["report", "{tmp}/no-such-run"],
        ["render", "{tmp}/no-such-run"],
    ],
)
def test_a_missing_run_directory_is_named(tmp_path, capsys, argv):
    argv = [a.format(tmp=tmp_path) for a in argv]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert "error:" in err and "no-such-run" in err and "Traceback" not in err


def test_a_malformed_config_file_is_named(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("league:\n  n_matches: [1, 2\n")
    assert cli.main(["train", "--config", str(bad), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("poem train: error: ") and "bad.yaml" in err
    assert not (tmp_path / "run").exists()


def test_the_progress_bar_counts_and_is_silent_off_a_terminal(monkeypatch, capsys):
    from poem.progress import progress_bar

    with progress_bar(3, "demo") as advance:  # stderr is not a terminal under pytest
        advance(2)
    assert capsys.readouterr().err == ""
    import io

    class Tty(io.StringIO):
        def isatty(self):
            return True

    fake = Tty()
    monkeypatch.setattr("sys.stderr", fake)
    with progress_bar(4, "demo", unit="steps") as advance:
        for _ in range(4):
            advance(1)
    assert "4/4" in fake.getvalue() and "steps" in fake.getvalue()
