"""A minimal PEP 517 build backend (wheel only) for this test package: no setuptools, no wheel
package, no network. It writes the package's modules, METADATA, WHEEL, entry_points.txt and
RECORD into a .whl (a zip file), which is all pip needs to install it."""

from __future__ import annotations

import base64
import hashlib
import tomllib
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _project() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]


def _files(name: str, version: str, project: dict) -> dict[str, bytes]:
    package = name.replace("-", "_")
    out = {p.relative_to(ROOT).as_posix(): p.read_bytes() for p in sorted((ROOT / package).rglob("*.py"))}
    info = f"{package}-{version}.dist-info"
    out[f"{info}/METADATA"] = f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n".encode()
    out[f"{info}/WHEEL"] = b"Wheel-Version: 1.0\nGenerator: canrig-test-backend\nRoot-Is-Purelib: true\nTag: py3-none-any\n"
    lines = []
    for group, eps in project.get("entry-points", {}).items():
        lines.append(f"[{group}]")
        lines += [f"{k} = {v}" for k, v in eps.items()]
        lines.append("")
    out[f"{info}/entry_points.txt"] = "\n".join(lines).encode()
    return out


def build_wheel(wheel_directory: str, config_settings: dict | None = None, metadata_directory: str | None = None) -> str:
    project = _project()
    name, version = project["name"], project["version"]
    filename = f"{name.replace('-', '_')}-{version}-py3-none-any.whl"
    files = _files(name, version, project)
    record_name = f"{name.replace('-', '_')}-{version}.dist-info/RECORD"
    record = []
    with zipfile.ZipFile(Path(wheel_directory) / filename, "w") as zf:
        for path, data in files.items():
            zf.writestr(path, data)
            digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
            record.append(f"{path},sha256={digest},{len(data)}")
        record.append(f"{record_name},,")
        zf.writestr(record_name, "\n".join(record) + "\n")
    return filename


def build_sdist(sdist_directory: str, config_settings: dict | None = None) -> str:
    raise NotImplementedError("this test package builds wheels only")
