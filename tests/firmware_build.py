"""What the firmware tests share: the example's folders, fwtool, the make call on
mk/firmware.mk into a temporary folder, the host and qemu runs, and the float bounds."""
from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT

FW = ROOT / "examples" / "firmware"
GEN = ROOT / "generated" / "ed7220c"
MK = ROOT / "mk" / "firmware.mk"

_spec = importlib.util.spec_from_file_location("fwtool", FW / "tools" / "fwtool.py")
fwtool = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fwtool)


def make(build: Path, *targets, check=True, timeout=600):
    cmd = ["make", "-f", str(MK), "-j2", "--no-print-directory", f"FW_BUILD={build}",
           f"FW_PY={sys.executable}", "STAMP=", *targets]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout)
    if check and proc.returncode != 0:
        raise AssertionError(f"{' '.join(cmd)} failed:\n{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}")
    return proc


HOST = {"controller_step": ("host/ftc_host", "hostf/ftc_host_float"),
        "ftc_tick": ("tick/ftc_host_tick", "tickf/ftc_host_tick_float")}
ARM_DIR = {"controller_step": "arm", "ftc_tick": "arm-ftc_tick"}


def need_cross_toolchain(folder) -> None:
    """Skips the test when the cross toolchain is missing and cannot be installed."""
    proc = make(folder, "firmware-toolchain", check=False)
    if proc.returncode != 0:
        pytest.skip("no arm-none-eabi-gcc + newlib and no way to install them: "
                    + (proc.stdout + proc.stderr).strip().splitlines()[-1])


# Float against double tracking, (relative RMS error difference, relative max error excess).
# controller_step: the float loop stays on the double trajectory (measured <= 8e-5 on the host
# over 10 s, <= 1.2e-3 in qemu over 3 s).  ftc_tick: the observers' sgn terms turn float
# rounding into other chattering, so only the error level is shared (measured 3.4-6.8 % RMS and
# -11 % to +10 % max over the joints on the host, 1.4-10.6 % RMS in qemu).
FLOAT_TRACKING = {"controller_step": (5e-3, 5e-3), "ftc_tick": (0.2, 0.25)}


def run_host(exe: Path, scenario: Path, csv: Path):
    proc = subprocess.run([str(exe), str(scenario), str(csv)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return fwtool.read_csv(csv), proc.stdout


def qemu(arm, law):
    proc = make(arm, "firmware-qemu-install", check=False)
    if proc.returncode != 0:
        pytest.skip("qemu-system-arm missing and not installable: " + (proc.stdout + proc.stderr).strip())
    folder = arm / ARM_DIR[law]
    cmd = ["qemu-system-arm", "-machine", "mps2-an386", "-cpu", "cortex-m4", "-nographic", "-monitor", "none",
           "-serial", "none", "-semihosting-config", "enable=on,target=native",
           "-icount", "shift=0,align=off,sleep=off", "-kernel", str(folder / "ftc_fw.elf")]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    log = run.stdout + run.stderr
    (folder / "qemu.log").write_text(log)
    return run.returncode, log
