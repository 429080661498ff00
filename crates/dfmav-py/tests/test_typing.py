"""The type stubs agree with the module: mypy checks a usage example against them, and every
public name of the module has a stub and a docstring."""

import inspect
import pathlib
import subprocess
import sys

import dfmav

HERE = pathlib.Path(__file__).resolve().parent


def test_mypy_accepts_the_usage_example():
    out = subprocess.run(
        [sys.executable, "-m", "mypy", "--strict", "--no-error-summary", str(HERE / "typing_example.py")],
        capture_output=True, text=True, cwd=HERE,
    )
    assert out.returncode == 0, out.stdout + out.stderr


def test_mypy_rejects_a_wrong_use():
    wrong = "import dfmav\nrun: dfmav.Run = dfmav.run('scenarios/hover.toml')\n"
    out = subprocess.run([sys.executable, "-m", "mypy", "--strict", "-c", wrong], capture_output=True, text=True, cwd=HERE)
    assert out.returncode != 0 and "Scenario" in out.stdout, out.stdout


def test_mypy_rejects_a_misspelt_variation():
    wrong = (
        "import dfmav\nsc = dfmav.Scenario.load('scenarios/hover.toml')\n"
        "rows = dfmav.sweep(sc, {'vehicle.mass': {'grdi': [1.0]}})\n"
    )
    out = subprocess.run([sys.executable, "-m", "mypy", "--strict", "-c", wrong], capture_output=True, text=True, cwd=HERE)
    assert out.returncode != 0 and "_Grid" in out.stdout, out.stdout


def test_the_usage_example_runs():
    sys.path.insert(0, str(HERE))
    import typing_example

    assert typing_example.session() > 0


def test_every_public_name_has_a_stub_and_a_docstring():
    stubs = (pathlib.Path(dfmav.__file__).parent / "__init__.pyi").read_text()
    for name in dfmav.__all__:
        obj = getattr(dfmav, name)
        assert f"def {name}(" in stubs or f"class {name}" in stubs, name
        assert inspect.getdoc(obj), name
        if inspect.isclass(obj):
            for member, value in vars(obj).items():
                if not member.startswith("_"):
                    assert inspect.getdoc(value), f"{name}.{member}"
                    assert f"def {member}(" in stubs or f"    {member}:" in stubs, f"{name}.{member}"
