"""The ``quadenv`` command line: the section3 table, the reproduce hand-off, a light --help."""

from __future__ import annotations

import subprocess
import sys
import types

import pytest

from quadenv.train.cli import main


def table(text: str) -> dict[float, list[float]]:
    """Rows of the printed table, keyed by time."""
    rows = {}
    for line in text.splitlines():
        fields = line.split()
        if len(fields) == 7:
            try:
                values = [float(f) for f in fields]
            except ValueError:
                continue
            rows[values[0]] = values[1:]
    return rows


def test_section3_table(capsys):
    assert main(["section3", "--method", "rk4", "--dt", "1e-3"]) == 0
    out = capsys.readouterr().out
    assert "t [s]" in out and "phi [deg]" in out
    rows = table(out)
    assert sorted(rows) == [0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0]
    assert rows[0.0] == [0.0] * 6
    x, y, z, phi, theta, psi = rows[2.0]
    assert rows[0.5][2] == pytest.approx(0.083, abs=0.005)  # climb
    assert rows[1.0][3] == pytest.approx(25.0, abs=1.5)  # roll
    assert rows[1.5][4] == pytest.approx(22.0, abs=1.5)  # pitch
    assert rows[1.5][5] - rows[1.0][5] == pytest.approx(10.6, abs=1.0)  # psi during pitch (E3)
    assert psi - rows[1.5][5] == pytest.approx(-4.5, abs=1.0)  # psi during yaw (E3)
    assert x > 0.5 and y < -1.0 and z < rows[1.5][2]
    assert "Paper" in out.splitlines()[-1]


def test_section3_options(capsys):
    assert (
        main(["section3", "--method", "rk4", "--dt", "0.01", "--every", "0.5", "--climb", "sine"]) == 0
    )
    out = capsys.readouterr().out
    rows = table(out)
    assert sorted(rows) == [0.0, 0.5, 1.0, 1.5, 2.0]
    assert rows[0.5][2] == pytest.approx(0.074, abs=0.003)
    assert "climb = sine" in out


@pytest.mark.parametrize(
    "argv", [["--dt", "0"], ["--dt", "0.3", "--every", "0.3"], ["--dt", "0.01", "--every", "0.015"]]
)
def test_section3_bad_arguments(capsys, argv):
    assert main(["section3", "--method", "rk4", *argv]) == 2
    assert "error" in capsys.readouterr().err


def test_unknown_arguments_and_commands():
    with pytest.raises(SystemExit) as exit_info:
        main(["section3", "--bogus"])
    assert exit_info.value.code == 2
    with pytest.raises(SystemExit):
        main(["fly"])


def test_no_command_prints_help(capsys):
    assert main([]) == 2
    assert "section3" in capsys.readouterr().out


def test_reproduce_hands_its_arguments_over(monkeypatch):
    seen = []
    fake = types.ModuleType("quadenv.baselines.reproduce")
    fake.main = lambda argv: seen.append(argv) or 0
    monkeypatch.setitem(sys.modules, "quadenv.baselines.reproduce", fake)
    assert main(["reproduce", "--figure", "5", "--help"]) == 0
    assert seen == [["--figure", "5", "--help"]]


def test_reproduce_missing_module_is_a_clear_error(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "quadenv.baselines.reproduce", None)
    assert main(["reproduce"]) == 2
    assert "quadenv.baselines.reproduce" in capsys.readouterr().err


def test_help_is_light():
    code = (
        "import sys\n"
        "from quadenv.train.cli import main\n"
        "try:\n"
        "    main(['--help'])\n"
        "except SystemExit:\n"
        "    pass\n"
        # the CLI lives in quadenv.train, so the light `import quadenv` (registration) is paid
        "heavy = ('numba', 'torch', 'stable_baselines3', 'quadenv.envs', 'quadenv.sim.dynamics')\n"
        "print([m for m in heavy if m in sys.modules])\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "section3" in result.stdout
    assert result.stdout.strip().splitlines()[-1] == "[]"
