"""scripts/install.sh: the PEP 668 detection and the virtual environment it leads to, tried on
fake interpreters (nothing is installed), and constraints.txt against pyproject.toml's ranges."""

import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest
import tomllib
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]
INSTALL = ROOT / "scripts" / "install.sh"


def _shell(snippet: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    """``snippet`` run by bash with install.sh's functions loaded (sourcing it runs nothing)."""
    return subprocess.run(["bash", "-c", f'source "{INSTALL}"; {snippet}'], cwd=cwd, capture_output=True, text=True)


def _fake_python(tmp_path: Path, stdlib: Path) -> Path:
    """An interpreter whose standard library is ``stdlib`` (what install.sh asks it) and that
    makes virtual environments with this test's Python (without pip: quick)."""
    fake = tmp_path / "fake_python3"
    fake.write_text(f'#!/bin/sh\nif [ "$1" = -c ]; then echo "{stdlib}"; exit 0; fi\n'
                    f'if [ "$1 $2" = "-m venv" ]; then exec "{sys.executable}" -m venv --without-pip "$3"; fi\n'
                    'exit 3\n')
    fake.chmod(0o755)
    return fake


def test_the_pep668_marker_is_detected(tmp_path):
    managed, plain = tmp_path / "managed", tmp_path / "plain"
    managed.mkdir()
    plain.mkdir()
    (managed / "EXTERNALLY-MANAGED").write_text("[externally-managed]\nError=use apt\n")
    assert _shell(f'externally_managed "{managed}"').returncode == 0
    assert _shell(f'externally_managed "{plain}"').returncode == 1
    assert _shell('externally_managed ""').returncode == 1  # a virtual environment


def test_this_python_is_used_as_it_is(tmp_path):
    """This machine's Python (pip allowed), or the virtual environment the tests run in (install.sh's
    .venv where the system's is externally managed), is installed into directly; a virtual
    environment's Python reports no system standard library."""
    out = _shell(f'system_stdlib "{sys.executable}"; project_python "{sys.executable}"', cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    in_venv = sys.prefix != sys.base_prefix
    assert out.stdout.split() == [*([] if in_venv else [sysconfig.get_path("stdlib")]), sys.executable]
    assert not (tmp_path / ".venv").exists()
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(tmp_path / "env")], check=True)
    assert _shell(f'system_stdlib "{tmp_path / "env" / "bin" / "python"}"').stdout.strip() == ""


def test_an_externally_managed_python_gets_a_virtual_environment(tmp_path):
    stdlib = tmp_path / "usr" / "lib" / "python3.11"
    stdlib.mkdir(parents=True)
    (stdlib / "EXTERNALLY-MANAGED").write_text("[externally-managed]\n")
    fake = _fake_python(tmp_path, stdlib)
    project = tmp_path / "project"
    project.mkdir()
    first = _shell(f'project_python "{fake}"', cwd=project)
    assert first.returncode == 0, first.stderr
    venv_python = project / ".venv" / "bin" / "python"
    assert first.stdout.strip() == str(venv_python) and venv_python.is_file()
    made = (project / ".venv" / "pyvenv.cfg").stat().st_mtime_ns
    again = _shell(f'project_python "{fake}"', cwd=project)  # a second run reuses it
    assert again.stdout.strip() == str(venv_python)
    assert (project / ".venv" / "pyvenv.cfg").stat().st_mtime_ns == made
    # The same fake interpreter without the marker is used as it is.
    (stdlib / "EXTERNALLY-MANAGED").unlink()
    other = tmp_path / "other"
    other.mkdir()
    assert _shell(f'project_python "{fake}"', cwd=other).stdout.strip() == str(fake)
    assert not (other / ".venv").exists()


def test_bad_arguments_are_refused():
    out = subprocess.run(["bash", str(INSTALL), "--nope"], capture_output=True, text=True)
    assert out.returncode == 2 and "unknown argument: --nope" in out.stderr
    usage = subprocess.run(["bash", str(INSTALL), "--help"], capture_output=True, text=True)
    assert usage.returncode == 0 and "--test" in usage.stdout and "EXTERNALLY-MANAGED" in usage.stdout
    assert "--interop" in usage.stdout


def _pins() -> dict[str, Version]:
    lines = (ROOT / "constraints.txt").read_text().splitlines()
    pins = [Requirement(line) for line in lines if line.strip() and not line.startswith("#")]
    assert all(len(p.specifier) == 1 and next(iter(p.specifier)).operator == "==" for p in pins)
    return {canonicalize_name(p.name): Version(next(iter(p.specifier)).version) for p in pins}


def test_constraints_pin_every_requirement_within_its_range():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    pins = _pins()
    for text in project["dependencies"] + project["optional-dependencies"]["test"]:
        req = Requirement(text)
        assert any(s.operator == "<" for s in req.specifier), f"{text}: no upper bound"
        pin = pins.get(canonicalize_name(req.name))
        assert pin is not None and pin in req.specifier, f"{text}: constraints.txt pins {pin}"


@pytest.mark.parametrize("name", ["torch", "drake", "numpy"])
def test_constraints_are_this_environments_versions(name):
    """The pins are the CI's versions (a local label like torch's +cpu left out), and install.sh's
    torch pin agrees with them."""
    from importlib.metadata import version

    assert _pins()[name] == Version(Version(version(name)).public)
    if name == "torch":
        assert f'"torch=={_pins()["torch"]}"' in INSTALL.read_text()
