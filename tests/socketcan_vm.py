"""``python tests/socketcan_vm.py`` (``make test-socketcan``): the SocketCAN tests in a VM.

A machine whose kernel has no AF_CAN (containers, Firecracker guests, CI runners) cannot open
``vcan0``, so every test marked ``socketcan`` skips there. This tool boots a real Linux kernel
(Debian's ``linux-image-amd64``, ``vcan`` as a module) under QEMU with virtme-ng, which mounts the
host's own root filesystem read-only inside the guest (9p, with writable tmpfs overlays on
``/etc /lib /home /opt /srv /usr /var /tmp`` that vanish with the VM), so the guest runs this
checkout and its ``.venv`` unchanged. Inside, it creates ``vcan0`` and ``vcan1`` and runs
``pytest -m socketcan --durations=0 tests/test_socketcan_*.py`` (each test's time under emulation at the end
of its output). The only folder the guest can write on the host is the output folder
(``--out``, passed to virtme-ng as ``--rwdir``): pytest's output (``pytest.txt``), a JUnit XML
report (``junit.xml``) and the stage times (``stages.json``) land there. The exit status is
pytest's (virtme-ng returns the guest command's status).

Stages, each timed and printed:

1. **install**: what is missing, and only that: the Debian packages ``qemu-system-x86``,
   ``linux-image-amd64``, ``can-utils`` and ``busybox-static`` (virtme-ng builds its initramfs
   with a static busybox) with ``apt-get`` (as root; otherwise the tool prints the command and
   exits 2), and virtme-ng from PyPI (the ``socketcan`` extra of pyproject.toml) into the
   interpreter's environment.
2. **boot**: from starting virtme-ng until the guest reports ``vcan0`` and ``vcan1`` up.
3. **tests**: pytest inside the guest, until the VM has stopped.

QEMU runs without KVM by default (``--disable-kvm``: software emulation, several times slower
than the host, but it boots where KVM hangs); ``--kvm`` tries hardware virtualisation.

Exit status: pytest's (0 all passed, 1 failures, 5 no test ran ...), 2 the VM cannot be set up
(missing packages and not root, no kernel with vcan, no checkout), 3 the guest could not create
the vcan buses, 124 the VM ran past ``--timeout`` (it is killed), 130 interrupted (the VM is
killed; what the guest wrote to the output folder stays).
"""

from __future__ import annotations

import argparse
import json
import os
import selectors
import shlex
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

__all__ = ["DEBIAN_PACKAGES", "find_kernel", "main", "missing_packages"]

#: Debian packages the VM needs, each with the file that shows it is installed.
DEBIAN_PACKAGES: dict[str, str] = {
    "qemu-system-x86": "/usr/bin/qemu-system-x86_64",
    "can-utils": "/usr/bin/candump",
    "busybox-static": "/bin/busybox",
    "linux-image-amd64": "",  # a kernel with vcan as a module: see find_kernel
}
#: Printed by the guest once the buses are up: the end of the boot stage.
READY = "canrig-vm: buses up:"
BUSES = ("vcan0", "vcan1")
#: What pytest collects in the guest (tests/conftest.py refuses a ``socketcan`` test elsewhere).
TESTS = "tests/test_socketcan_*.py"
ROOT = Path(__file__).resolve().parents[1]


def _say(text: str) -> None:
    print(f"socketcan-vm: {text}", flush=True)


def find_kernel(boot: Path = Path("/boot"), modules: Path = Path("/lib/modules")) -> Path | None:
    """The newest ``/boot/vmlinuz-<version>`` whose modules include ``vcan``, or ``None``."""
    found = []
    for image in boot.glob("vmlinuz-*"):
        version = image.name.removeprefix("vmlinuz-")
        if any((modules / version / "kernel/drivers/net/can").glob("vcan.ko*")):
            found.append(image)
    return max(found, key=lambda p: p.stat().st_mtime) if found else None


def _is_static(path: Path) -> bool:
    """A 64-bit ELF executable without a program interpreter (PT_INTERP): statically linked."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(64)
            if head[:5] != b"\x7fELF\x02":
                return False
            phoff = int.from_bytes(head[0x20:0x28], "little")
            size, count = int.from_bytes(head[0x36:0x38], "little"), int.from_bytes(head[0x38:0x3A], "little")
            fh.seek(phoff)
            table = fh.read(size * count)
    except OSError:
        return False
    return all(int.from_bytes(table[i : i + 4], "little") != 3 for i in range(0, len(table), size or 1))


def missing_packages() -> list[str]:
    """The Debian packages of :data:`DEBIAN_PACKAGES` this machine lacks."""
    out = []
    for pkg, probe in DEBIAN_PACKAGES.items():
        if pkg == "linux-image-amd64":
            ok = find_kernel() is not None
        elif pkg == "busybox-static":
            ok = _is_static(Path(probe))
        else:
            ok = Path(probe).exists()
        if not ok:
            out.append(pkg)
    return out


def _vng() -> Path:
    return Path(sys.executable).parent / "vng"


def install(allow: bool) -> None:
    """Install what is missing (stage 1).

    :raises SystemExit: 2 when something is missing and cannot be installed here.
    """
    missing = missing_packages()
    if missing:
        cmd = ["apt-get", "install", "-y", "-q", "--no-install-recommends", *missing]
        if not allow or os.geteuid() != 0 or shutil.which("apt-get") is None:
            _say(f"missing Debian packages: {' '.join(missing)}; install them with: sudo {shlex.join(cmd)}")
            raise SystemExit(2)
        _say(f"installing {' '.join(missing)} with apt-get")
        env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
        for step in (["apt-get", "update", "-q"], cmd):
            if subprocess.run(step, check=False, env=env, stdin=subprocess.DEVNULL).returncode != 0:
                _say(f"failed: {shlex.join(step)}")
                raise SystemExit(2)
        still = missing_packages()
        if still:
            _say(f"still missing after apt-get: {' '.join(still)} (no kernel with vcan in /boot?)")
            raise SystemExit(2)
    if not _vng().exists():
        if not allow:
            _say(f"virtme-ng is not installed in {sys.prefix}: pip install -e '{ROOT}[socketcan]'")
            raise SystemExit(2)
        _say("installing virtme-ng (the socketcan extra) with pip")
        pip = [sys.executable, "-m", "pip", "install", "-q", "--disable-pip-version-check", "-e", f"{ROOT}[socketcan]"]
        if subprocess.run(pip, check=False, stdin=subprocess.DEVNULL).returncode != 0 or not _vng().exists():
            _say(f"failed: {shlex.join(pip)}")
            raise SystemExit(2)


def guest_script(
    out: Path, pytest_args: list[str], command: str | None, timeout_s: float = 3600.0, emulated: bool = True
) -> str:
    """The shell script the guest runs: the buses, then pytest (or *command*) in this checkout,
    stopped after *timeout_s* seconds; *emulated*: the VM runs without KVM (``CANRIG_VM_EMULATED=1``
    in the guest, for the tests whose timing a software-emulated CPU cannot meet)."""
    py = shlex.quote(sys.executable)
    buses = " ".join(BUSES)
    if command is None:
        run = (
            f"{py} -m pytest -m socketcan -p no:cacheprovider -o junit_family=xunit1 --durations=0 "
            f"--junitxml={shlex.quote(str(out / 'junit.xml'))} {TESTS} {shlex.join(pytest_args)}"
        )
    else:
        run = command
    return f"""#!/bin/bash
# written by tests/socketcan_vm.py; runs inside the VM
set -u
modprobe vcan || {{ echo "canrig-vm: modprobe vcan failed"; exit 3; }}
for b in {buses}; do
    ip link add dev "$b" type vcan && ip link set up "$b" || {{ echo "canrig-vm: cannot create $b"; exit 3; }}
done
echo "{READY} {buses} (kernel $(uname -r), $(nproc) CPUs)"
cd {shlex.quote(str(ROOT))}
export PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 HOME=/tmp CANRIG_VM=1 CANRIG_VM_EMULATED={int(emulated)}
# the guest stops by itself at the deadline, also if the host side was killed
timeout -k 10 {int(timeout_s)} bash -c {shlex.quote(run)} 2>&1 | tee {shlex.quote(str(out / "pytest.txt"))}
exit "${{PIPESTATUS[0]}}"
"""


def vng_argv(kernel: Path, out: Path, args: argparse.Namespace) -> list[str]:
    """The virtme-ng command line that boots *kernel* and runs the guest script."""
    argv = [str(_vng()), "--run", str(kernel), "--user", "root", "--memory", args.memory, "--cpus", str(args.cpus)]
    if not args.kvm:
        argv.append("--disable-kvm")
    return [*argv, "--rwdir", str(out), "--exec", f"bash {shlex.quote(str(out / 'guest.sh'))}"]


def _stop(proc: subprocess.Popen[str]) -> None:
    """Stop virtme-ng and QEMU: their own process group, started by us (its id is the PID)."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        if proc.poll() is not None:
            return
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            continue


def boot_and_test(kernel: Path, out: Path, args: argparse.Namespace, times: dict[str, float]) -> int:
    """Stages 2 and 3: boot, wait for the buses, stream the guest's output; pytest's exit status."""
    env = {**os.environ, "PATH": f"{_vng().parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    argv = vng_argv(kernel, out, args)
    _say(f"booting {kernel.name} ({'KVM' if args.kvm else 'software emulation, no KVM'}): {shlex.join(argv)}")
    t0 = time.monotonic()
    proc = subprocess.Popen(
        argv,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        # the guest's stderr too: QEMU reopens /proc/self/fd/2, which would truncate a log file
        stderr=subprocess.STDOUT,
        text=True,
        errors="replace",
        env=env,
        cwd=ROOT,
        start_new_session=True,
    )
    ready: float | None = None
    try:
        assert proc.stdout is not None
        deadline = t0 + args.timeout
        sel = selectors.DefaultSelector()
        sel.register(proc.stdout, selectors.EVENT_READ)
        while True:
            if time.monotonic() > deadline:
                _say(f"the VM ran past --timeout {args.timeout:g} s: killed")
                return 124
            if not sel.select(timeout=1.0):
                continue
            line = proc.stdout.readline()
            if not line:
                break
            sys.stdout.write(line)
            sys.stdout.flush()
            if ready is None and line.startswith(READY):
                ready = time.monotonic()
                times["boot_s"] = ready - t0
                _say(f"boot: {times['boot_s']:.1f} s")
        rc = proc.wait(max(1.0, deadline - time.monotonic()))
    except subprocess.TimeoutExpired:
        _say(f"the VM ran past --timeout {args.timeout:g} s: killed")
        return 124
    finally:
        _stop(proc)
        end = time.monotonic()
        if ready is None:
            times["boot_s"] = end - t0
        else:
            times["tests_s"] = end - ready
    if ready is None and rc == 0:
        rc = 3  # the guest ended without bringing the buses up
    return rc


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python tests/socketcan_vm.py",
        description=__doc__.split("\n\n", 1)[0] if __doc__ else None,
        epilog="Arguments after -- go to pytest inside the VM, e.g. -- -k lockstep -x.",
    )
    p.add_argument(
        "--out", type=Path, default=ROOT / "runs" / "socketcan-vm", help="output folder (default %(default)s)"
    )
    p.add_argument("--kernel", type=Path, help="kernel image (default: the newest /boot/vmlinuz-* with vcan)")
    p.add_argument("--memory", default="4G", help="guest memory (default %(default)s)")
    p.add_argument("--cpus", type=int, default=2, help="guest CPUs (default %(default)s)")
    p.add_argument("--kvm", action="store_true", help="use KVM (default: software emulation; KVM hung on some hosts)")
    p.add_argument("--timeout", type=float, default=3600.0, help="kill the VM after S seconds (default %(default)s)")
    p.add_argument("--no-install", action="store_true", help="install nothing: exit 2 if something is missing")
    p.add_argument("--command", help="run this shell command in the guest instead of pytest (the buses are up)")
    return p


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    pytest_args: list[str] = []
    if "--" in argv:
        i = argv.index("--")
        argv, pytest_args = argv[:i], argv[i + 1 :]
    args = build_parser().parse_args(argv)
    if not (ROOT / "pyproject.toml").is_file() or not (ROOT / "tests").is_dir():
        _say(f"{ROOT} is not a canrig checkout (no pyproject.toml and tests/): the VM runs a checkout's tests")
        return 2
    times: dict[str, float] = {}
    t = time.monotonic()
    try:
        install(allow=not args.no_install)
    except SystemExit as exc:
        return int(exc.code or 2)
    times["install_s"] = time.monotonic() - t
    _say(f"install: {times['install_s']:.1f} s")
    kernel = args.kernel or find_kernel()
    if kernel is None or not kernel.is_file():
        _say(f"no kernel image with the vcan module (looked for {args.kernel or '/boot/vmlinuz-*'})")
        return 2
    out = args.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    for name in ("pytest.txt", "junit.xml", "stages.json"):
        (out / name).unlink(missing_ok=True)
    (out / "guest.sh").write_text(
        guest_script(out, pytest_args, args.command, args.timeout, emulated=not args.kvm), encoding="utf-8"
    )
    rc = 130

    def _terminate(signum: int, _frame: object) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, _terminate)
    try:
        rc = boot_and_test(kernel, out, args, times)
    except KeyboardInterrupt:
        _say("interrupted: the VM was stopped")
    times = {k: round(v, 1) for k, v in times.items()}
    (out / "stages.json").write_text(json.dumps({**times, "exit_code": rc, "kernel": str(kernel)}, indent=2) + "\n")
    parts = [f"{k.removesuffix('_s')} {v:.1f} s" for k, v in times.items()]
    _say(f"{', '.join(parts)}; exit {rc}; output in {out}")
    return rc


if __name__ == "__main__":
    sys.exit(main())
