"""``tests/socketcan_vm.py`` (``make test-socketcan``) on the host, without booting a VM: kernel
choice, what counts as installed, the guest's script, exit status, stage times, the VM stopped on
timeout. The VM itself is exercised by ``make test-socketcan`` (docs/socketcan.md)."""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import pytest
import socketcan_vm as vm


def test_find_kernel_takes_the_newest_image_with_vcan(tmp_path):
    boot, mods = tmp_path / "boot", tmp_path / "modules"
    boot.mkdir()
    for i, (version, has_vcan) in enumerate([("6.1.0-1", True), ("6.1.0-2", True), ("6.9.0-fc", False)]):
        image = boot / f"vmlinuz-{version}"
        image.write_bytes(b"")
        os.utime(image, (1000 + i, 1000 + i))
        if has_vcan:
            (mods / version / "kernel/drivers/net/can").mkdir(parents=True)
            (mods / version / "kernel/drivers/net/can" / "vcan.ko.xz").write_bytes(b"")
    assert vm.find_kernel(boot, mods) == boot / "vmlinuz-6.1.0-2"
    assert vm.find_kernel(boot, tmp_path / "none") is None


def test_is_static(tmp_path):
    assert not vm._is_static(Path(sys.executable).resolve())  # a dynamically linked ELF
    (tmp_path / "text").write_text("#!/bin/sh\n")
    assert not vm._is_static(tmp_path / "text")
    assert not vm._is_static(tmp_path / "missing")


def test_guest_script_brings_up_both_buses_then_runs_the_marked_tests(tmp_path):
    script = vm.guest_script(tmp_path, ["-k", "lockstep and sea"], None, timeout_s=600)
    assert "modprobe vcan" in script
    assert "for b in vcan0 vcan1; do" in script and "type vcan" in script
    assert vm.READY in script and "CANRIG_VM=1" in script
    assert "-m socketcan" in script and "tests/test_socketcan_*.py" in script
    assert "--durations=0" in script  # how long each test took under emulation, in pytest.txt
    assert f"--junitxml={tmp_path / 'junit.xml'}" in script and "'lockstep and sea'" in script
    assert "timeout -k 10 600 " in script and 'exit "${PIPESTATUS[0]}"' in script


def test_missing_packages_without_permission_exit_2(monkeypatch, capsys):
    monkeypatch.setattr(vm, "missing_packages", lambda: ["can-utils", "busybox-static"])
    with pytest.raises(SystemExit) as exc:
        vm.install(allow=False)
    assert exc.value.code == 2
    out = capsys.readouterr().out
    assert "missing Debian packages: can-utils busybox-static" in out
    assert "apt-get install -y -q --no-install-recommends can-utils busybox-static" in out


def _fake_vng(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "vng"
    path.write_text(f"#!/bin/bash\necho $$ > {tmp_path / 'pid'}\n{body}\n")
    path.chmod(0o755)
    return path


def _args(timeout: float) -> argparse.Namespace:
    return argparse.Namespace(memory="1G", cpus=1, kvm=False, timeout=timeout)


def test_exit_status_and_stage_times_come_from_the_guest(tmp_path, monkeypatch):
    monkeypatch.setattr(vm, "_vng", lambda: _fake_vng(tmp_path, f'echo "{vm.READY} vcan0 vcan1"; exit 7'))
    times: dict[str, float] = {}
    assert vm.boot_and_test(tmp_path / "vmlinuz", tmp_path, _args(60), times) == 7
    assert set(times) == {"boot_s", "tests_s"}


def test_a_guest_that_never_brings_the_buses_up_fails(tmp_path, monkeypatch):
    monkeypatch.setattr(vm, "_vng", lambda: _fake_vng(tmp_path, "echo booting; exit 0"))
    assert vm.boot_and_test(tmp_path / "vmlinuz", tmp_path, _args(60), {}) == 3


def test_timeout_kills_the_vm(tmp_path, monkeypatch):
    monkeypatch.setattr(vm, "_vng", lambda: _fake_vng(tmp_path, f'echo "{vm.READY}"; sleep 600 & wait'))
    t0 = time.monotonic()
    assert vm.boot_and_test(tmp_path / "vmlinuz", tmp_path, _args(3), {}) == 124
    assert time.monotonic() - t0 < 60
    pid = int((tmp_path / "pid").read_text())
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
