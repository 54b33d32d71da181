"""Reproducible builder of the arm2 FMUs on top of pythonfmu.

pythonfmu's own builder stamps each FMU with a fresh ``uuid1()`` GUID, the build
time and the zip entries' modification times, so two builds of the same sources
differ. This builder packs the same layout (slave script and its modules under
``resources/``, pythonfmu embedded, its export binaries under ``binaries/``) with:

* a GUID derived from a SHA-256 of the model description and every embedded file,
  so it changes whenever the interface or the code changes, and only then;
* no ``generationDateAndTime``; zip entries sorted, dated ``SOURCE_DATE_EPOCH``
  (default 1980-01-01) with fixed permissions.

The model description is produced by the slave's own ``to_xml()`` in a fresh Python
process, so build-time imports never leak into the caller's modules.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.dom.minidom import parseString
from xml.etree.ElementTree import fromstring, tostring

import pythonfmu

FMUS_DIR = Path(__file__).resolve().parent
#: The shared slave base and its two companions, embedded in every FMU (top-level names).
COMMON_MODULES = tuple(FMUS_DIR / "common" / f"{name}.py" for name in (
    "conforming_slave", "conforming_description", "conforming_slave_state"))
GUID_NAMESPACE = uuid.UUID("6f1f3c52-6a59-4c36-9d4e-8a0b2f6d1e21")


@dataclass(frozen=True)
class FmuSource:
    """Where one FMU's sources live.

    Attributes
    ----------
    model_identifier : str
        FMI model identifier, also the slave module and class name.
    folder : Path
        The FMU's source folder under ``fmus/``.
    modules : tuple of str
        Runtime modules beside the slave (unique top-level names).
    """

    model_identifier: str
    folder: Path
    modules: tuple[str, ...]

    @property
    def script(self) -> Path:
        return self.folder / f"{self.model_identifier}.py"

    def embedded_files(self) -> dict[str, Path]:
        """Archive path under ``resources/`` -> source file."""
        files = {self.script.name: self.script}
        files.update((module.name, module) for module in COMMON_MODULES)
        for module in self.modules:
            files[f"{module}.py"] = self.folder / f"{module}.py"
        pythonfmu_dir = Path(pythonfmu.__file__).parent
        for path in sorted(pythonfmu_dir.glob("*.py")):
            files[f"pythonfmu/{path.name}"] = path
        readme = self.folder / "readme.md"
        if readme.exists():
            files["readme.md"] = readme
        return files


# The joint motor's runtime modules, split by concept (fmus/joint_motor/readme.md).
JOINT_MOTOR_MODULES = ("joint_motor_slave", "joint_motor_model", "joint_motor_plant",
                       "joint_motor_energy", "joint_motor_control", "joint_motor_limits",
                       "joint_motor_friction")

FMU_SOURCES: dict[str, FmuSource] = {
    # One model source, two FMUs: the joint kind fixes the units of the joint side.
    "JointMotorRevolute": FmuSource("JointMotorRevolute", FMUS_DIR / "joint_motor",
                                    JOINT_MOTOR_MODULES),
    "JointMotorPrismatic": FmuSource("JointMotorPrismatic", FMUS_DIR / "joint_motor",
                                     JOINT_MOTOR_MODULES),
    "QuinticPlanner": FmuSource("QuinticPlanner", FMUS_DIR / "quintic_planner",
                                ("quintic_planner_model",)),
    "BodyTilt": FmuSource("BodyTilt", FMUS_DIR / "body_tilt",
                          ("body_tilt_arm",
                           "body_tilt_model")),
}

_DESCRIBE = """
import importlib, sys
from xml.etree.ElementTree import tostring
sys.path.insert(0, sys.argv[1])
module = importlib.import_module(sys.argv[2])
slave = getattr(module, sys.argv[2])(instance_name="build", resources=sys.argv[1])
sys.stdout.write(tostring(slave.to_xml(), encoding="unicode"))
"""


class BuildError(RuntimeError):
    """An FMU could not be built from its sources."""


def _zip_time() -> tuple[int, int, int, int, int, int]:
    epoch = int(os.environ.get("SOURCE_DATE_EPOCH", "315532800"))  # 1980-01-01
    stamp = time.gmtime(max(epoch, 315532800))
    return stamp[:6]


def export_binaries() -> list[tuple[str, Path]]:
    """pythonfmu's wrapper binaries an FMU carries: (platform folder, file), sorted."""
    root = Path(pythonfmu.__file__).parent / "resources" / "binaries"
    found = []
    for path in sorted(root.rglob("*")):
        if path.is_file() and path.suffix in (".so", ".dll", ".dylib"):
            found.append((path.parent.name, path))
    return found


#: Environment variable naming a folder where model descriptions are kept between
#: processes (set by the mutation-test runner, whose every mutant is a new test session
#: that would otherwise describe each test FMU again). Unset: nothing is cached.
DESCRIPTION_CACHE = "ARM2_DESCRIPTION_CACHE"


def model_description_xml(source: FmuSource) -> str:
    """The slave's model description (GUID not yet stamped), from a fresh process.

    With :data:`DESCRIPTION_CACHE` set, a description is reused when the identifier, the
    interpreter and every embedded file are byte-identical to an earlier build's."""
    cache = os.environ.get(DESCRIPTION_CACHE)
    if not cache:
        return _describe(source)
    key = hashlib.sha256(f"{source.model_identifier}\0{sys.version}".encode())
    for arcname, path in sorted(source.embedded_files().items()):
        key.update(b"\0" + arcname.encode() + b"\0" + path.read_bytes())
    kept = Path(cache) / f"{key.hexdigest()}.xml"
    if kept.is_file():
        return kept.read_text(encoding="utf-8")
    text = _describe(source)
    kept.parent.mkdir(parents=True, exist_ok=True)
    partial = kept.with_name(f"{kept.name}.{os.getpid()}.part")
    partial.write_text(text, encoding="utf-8")
    os.replace(partial, kept)  # concurrent builders write the same text
    return text


def _describe(source: FmuSource) -> str:
    with tempfile.TemporaryDirectory(prefix="arm2fmu_") as tmp:
        for arcname, path in source.embedded_files().items():
            target = Path(tmp) / arcname
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(path.read_bytes())
        result = subprocess.run(
            [sys.executable, "-c", _DESCRIBE, tmp, source.model_identifier],
            capture_output=True, text=True, cwd=tmp,
        )
    if result.returncode != 0:
        last = (result.stderr.strip().splitlines() or ["no output"])[-1]
        raise BuildError(f"{source.script}: cannot produce the model description: {last}")
    return result.stdout


def build_fmu(name: str | FmuSource, dest: Path) -> Path:
    """Build FMU ``name`` (a key of :data:`FMU_SOURCES`, or any source) into ``dest``.

    Returns
    -------
    Path
        ``dest / f"{name}.fmu"``; the bytes depend only on the sources.
    """
    source = FMU_SOURCES[name] if isinstance(name, str) else name
    name = source.model_identifier
    files = source.embedded_files()
    root = fromstring(model_description_xml(source))

    digest = hashlib.sha256()
    root.set("guid", "")
    digest.update(tostring(root))
    for arcname, path in sorted(files.items()):
        digest.update(arcname.encode())
        digest.update(path.read_bytes())
    guid = uuid.uuid5(GUID_NAMESPACE, digest.hexdigest())
    root.set("guid", "{" + str(guid) + "}")
    xml_bytes = parseString(tostring(root, encoding="UTF-8")).toprettyxml(
        indent="  ", encoding="UTF-8")

    entries: list[tuple[str, bytes]] = [("modelDescription.xml", xml_bytes)]
    for arcname, path in files.items():
        entries.append((f"resources/{arcname}", path.read_bytes()))
    entries.append(("resources/slavemodule.txt", name.encode()))
    if (source.folder / "readme.md").exists():
        entries.append(("documentation/readme.md", (source.folder / "readme.md").read_bytes()))
    for platform, path in export_binaries():
        entries.append((f"binaries/{platform}/{name}{path.suffix}", path.read_bytes()))

    return write_zip(dest / f"{name}.fmu", entries)


def write_zip(target: Path, entries: list[tuple[str, bytes]]) -> Path:
    """Write a reproducible zip: entries sorted, fixed dates and permissions.

    The archive is written beside ``target`` under a name of its own (so concurrent
    builds of the same target never share a file) and renamed into place atomically:
    a reader sees the old file or the new complete one, and the last build wins.
    """
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part", dir=target.parent)
    partial = Path(name)
    stamp = _zip_time()
    try:
        with os.fdopen(fd, "wb") as raw, zipfile.ZipFile(raw, "w") as archive:
            for arcname, data in sorted(entries):
                info = zipfile.ZipInfo(arcname, date_time=stamp)
                info.compress_type = zipfile.ZIP_DEFLATED
                info.external_attr = 0o644 << 16
                archive.writestr(info, data)
        os.chmod(partial, 0o644)
        os.replace(partial, target)
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
    return target


def build_all(dest: Path) -> list[Path]:
    """Build every FMU of the project into ``dest``; returns their paths."""
    return [build_fmu(name, dest) for name in FMU_SOURCES]


def main() -> None:  # pragma: no cover - thin script entry
    dest = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("build")
    print(json.dumps([str(p) for p in build_all(dest)], indent=1))


if __name__ == "__main__":  # pragma: no cover
    main()
