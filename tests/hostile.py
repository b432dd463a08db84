"""Helpers of the hostile-input tests: run the CLI in-process, snapshot a
directory tree, write edited scenarios."""

from __future__ import annotations

import hashlib
import os
import stat
import tomllib
from pathlib import Path

from spacearm.cli import main
from spacearm.output import STAGE_PREFIX
from spacearm.scenarios import SCENARIOS
from spacearm.scenarios.schema import dump_toml


def cli(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 1


def snapshot(root: Path) -> dict[str, tuple]:
    """Every entry under ``root``: kind and content (hash of a file, target of
    a link), so that two snapshots differ when anything was written, replaced
    or removed."""
    out: dict[str, tuple] = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            rel = str(p.relative_to(root))
            st = p.lstat()
            if stat.S_ISLNK(st.st_mode):
                out[rel] = ("link", os.readlink(p))
            elif stat.S_ISDIR(st.st_mode):
                out[rel] = ("dir",)
            elif stat.S_ISREG(st.st_mode):
                with open(p, "rb") as fh:
                    out[rel] = ("file", st.st_size, hashlib.sha1(fh.read()).hexdigest())
            else:
                out[rel] = ("other", stat.S_IFMT(st.st_mode))
    return out


def stages(root: Path) -> list[str]:
    """Staging directories left anywhere under ``root``."""
    return [str(p) for p in root.rglob(f"{STAGE_PREFIX}*")]


def one_line(err: str) -> str:
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err and "Warning" not in err, err
    return lines[0]


def raw(name: str = "paper") -> dict:
    return tomllib.loads(SCENARIOS[name].read_text())


def write_edited(path: Path, edit, base: str = "paper") -> Path:
    doc = raw(base)
    edit(doc)
    path.write_text(dump_toml(doc))
    return path


def check(tmp_path: Path, argv: list[str], culprits: list[str], capsys, code: int = 2,
          prefix: str = "") -> str:
    """Run ``argv`` in ``tmp_path``; assert the exit code, one stderr line
    (starting with ``prefix``) naming every culprit, an unchanged tree and no
    stage folder left."""
    before = snapshot(tmp_path)
    assert cli(argv) == code
    line = one_line(capsys.readouterr().err)
    assert line.startswith(prefix), line
    for c in culprits:
        assert c in line, (c, line)
    assert snapshot(tmp_path) == before
    assert stages(tmp_path) == [] and stages(tmp_path.parent) == []
    return line


# -- processes (Linux /proc) ------------------------------------------------------------

def children(pid: int) -> list[int]:
    """The pids whose parent is ``pid`` (zombies included)."""
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.append(int(d.name))
    return out


def alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie does not)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"
