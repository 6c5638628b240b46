"""The wheel, installed (not editable) into a fresh venv, works from any folder: the built-in
scenarios and campaigns and the generated ED-7220C ship inside it, `ftc_core.load()` finds them and a
user's own generated folders (by path, --generated DIR, $FTC_GENERATED), and the compiled
library goes to the user's cache directory, never into the installation.

The wheel is built from a copy of this checkout (pip's build isolation, from the configured index);
the fresh venv gets it with --no-deps, and the runtime's dependencies (numpy, control,
matplotlib) through one .pth line naming this environment's site-packages -- after the
venv's own, so ftc_core itself can only come from the wheel."""
import json
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BUILTIN = sorted(p.stem for p in (ROOT / "scenarios").glob("*.toml"))
CAMPAIGNS = sorted(p.stem for p in (ROOT / "campaigns").glob("*.toml"))
SMALL = """title = "a user's own arm"
robot = "myarm"
duration = 1.0
[reference]
elbow = { type = "hold", value = 0.5 }
"""


def _run(cmd, **kw):
    proc = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=900, **kw)
    assert proc.returncode == 0, f"{cmd}: {proc.returncode}\n{proc.stdout}\n{proc.stderr}"
    return proc


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    root = tmp_path_factory.mktemp("install")
    source = root / "source"          # a clean copy: no stale build/ of the checkout goes into the wheel
    shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns(".venv", ".git", "build", "out", "*.egg-info",
                                                                "__pycache__", ".pytest_cache"))
    _run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", root / "wheels", source])
    wheel = next((root / "wheels").glob("ftc_toolchain-*.whl"))
    venv = root / "venv"
    _run([sys.executable, "-m", "venv", venv])
    py = venv / "bin" / "python"
    _run([py, "-m", "pip", "install", "-q", "--no-deps", "--no-index", wheel])
    site = Path(_run([py, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"]).stdout.strip())
    (site / "zz_runtime_deps.pth").write_text(sysconfig.get_path("purelib") + "\n")
    work = root / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "FTC_CORE_CACHE", "FTC_GENERATED")}
    env["HOME"] = str(root / "home")
    return venv, py, work, env


def test_the_package_comes_from_the_wheel_with_its_data(installed):
    venv, py, work, env = installed
    code = "import ftc_core, codegen, ftc_input; print(ftc_core.__file__, codegen.__file__, ftc_input.__file__)"
    files = _run([py, "-c", code], cwd=work, env=env).stdout.split()
    assert all(Path(f).is_relative_to(venv) for f in files), files
    data = Path(files[0]).parent / "data"
    assert sorted(p.stem for p in (data / "scenarios").glob("*.toml")) == BUILTIN and "fig10" in BUILTIN
    assert sorted(p.stem for p in (data / "campaigns").glob("*.toml")) == CAMPAIGNS and "ed7220c" in CAMPAIGNS
    assert (data / "generated" / "ed7220c" / "manifest.json").is_file()


def test_ftc_version_and_list(installed):
    venv, py, work, env = installed
    assert "0.1.0" in _run([venv / "bin" / "ftc", "--version"], cwd=work, env=env).stdout
    lines = _run([venv / "bin" / "ftc", "list"], cwd=work, env=env).stdout.splitlines()
    assert [line.split()[0] for line in lines] == BUILTIN


def test_ftc_run_and_report_from_another_folder(installed):
    venv, py, work, env = installed
    _run([venv / "bin" / "ftc", "run", "fig10", "--quiet", "--check"], cwd=work, env=env)
    data = json.loads((work / "out" / "fig10" / "metrics.json").read_text())
    assert len(data["variants"]) == 6 and all(c["passed"] for c in data["claims"])
    _run([venv / "bin" / "ftc", "report", "--out", "rep", "--quiet", "--check"], cwd=work, env=env)
    assert list(json.loads((work / "rep" / "metrics.json").read_text())) == BUILTIN
    assert (work / "rep" / "results.md").read_text().startswith("| Figure |")
    assert "<img" in (work / "rep" / "report.html").read_text()


def test_ftc_campaign_by_name_and_by_path(installed):
    """Two short campaigns (one worker, runs of 10 s): the shipped one by name, a user's copy by path."""
    venv, py, work, env = installed
    ftc = venv / "bin" / "ftc"
    _run([ftc, "campaign", "ed7220c", "--runs", 2, "--workers", 1, "--out", "c1", "--quiet"], cwd=work, env=env)
    assert json.loads((work / "c1" / "summary.json").read_text())["runs"] == 2
    (work / "mine_campaign.toml").write_text((ROOT / "campaigns" / "ed7220c.toml").read_text())
    _run([ftc, "campaign", "mine_campaign.toml", "--runs", 1, "--workers", 1, "--quiet"], cwd=work, env=env)
    assert json.loads((work / "out" / "campaign-mine_campaign" / "summary.json").read_text())["runs"] == 1


def test_load_finds_the_builtin_model_and_the_users_own(installed):
    venv, py, work, env = installed
    code = "import ftc_core; r = ftc_core.load({}); print(r.folder.resolve(), r.n)"
    folder, n = _run([py, "-c", code.format("")], cwd=work, env=env).stdout.split()
    assert Path(folder).is_relative_to(venv) and n == "5"
    user = work / "models" / "myarm"                       # a user's generated folder, by another name
    shutil.copytree(ROOT / "generated" / "ed7220c", user)
    by_path = _run([py, "-c", code.format(repr(str(user)))], cwd=work, env=env).stdout.split()[0]
    by_env = _run([py, "-c", code.format("'myarm'")], cwd=work,
                  env={**env, "FTC_GENERATED": str(work / "models")}).stdout.split()[0]
    assert Path(by_path) == Path(by_env) == user.resolve()
    (work / "mine.toml").write_text(SMALL)
    _run([venv / "bin" / "ftc", "run", "mine.toml", "--generated", "models", "--quiet", "--out", "m"],
         cwd=work, env=env)
    assert json.loads((work / "m" / "metrics.json").read_text())["robot"] == "myarm"


def test_the_compiled_library_goes_to_the_users_cache(installed):
    venv, py, work, env = installed
    _run([py, "-c", "import ftc_core; ftc_core.load()"], cwd=work, env=env)
    assert list((Path(env["HOME"]) / ".cache" / "ftc_core").glob("ed7220c-*.so"))
    assert not any("ed7220c" in p.name for p in venv.rglob("*.so"))


def test_codegen_without_its_extra_says_what_to_install(installed):
    """casadi made unimportable, as in an install without the [codegen] extra."""
    venv, py, work, env = installed
    code = "import sys, runpy; sys.modules['casadi'] = None; runpy.run_module('codegen', run_name='__main__')"
    proc = subprocess.run([py, "-c", code, "--out", "g"], capture_output=True, text=True, cwd=work, env=env,
                          timeout=300)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and "pip install 'ftc-toolchain[codegen]'" in proc.stderr, proc.stderr
    assert "casadi" in proc.stderr and not (work / "g").exists()
