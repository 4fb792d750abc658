"""Shared fixtures: test data under $SINEW_SHARED, the `sinew` CLI binary ($SINEW_CLI, built by
scripts/test-py) and a JSON reference reader for .glb files."""

import json
import os
import pathlib
import struct
import subprocess

import pytest


def shared() -> pathlib.Path:
    root = os.environ.get("SINEW_SHARED")
    if root:
        p = pathlib.Path(root)
    else:
        p = pathlib.Path(__file__).resolve().parents[3].parent / "shared"
    if not (p / "gltf").is_dir():
        pytest.fail(f"test data not found at {p} (set SINEW_SHARED)")
    return p


@pytest.fixture(scope="session")
def gltf_dir() -> pathlib.Path:
    return shared() / "gltf"


@pytest.fixture(scope="session")
def fox_path(gltf_dir) -> pathlib.Path:
    return gltf_dir / "Fox" / "Fox.glb"


@pytest.fixture(scope="session")
def fox(fox_path):
    import sinew

    return sinew.Model.from_gltf(fox_path)


@pytest.fixture(scope="session")
def cli() -> str:
    exe = os.environ.get("SINEW_CLI")
    if not exe or not os.access(exe, os.X_OK):
        pytest.fail("SINEW_CLI must name the built `sinew` binary (scripts/test-py sets it)")
    return exe


def run_cli(cli: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([cli, *args], check=True, capture_output=True, text=True)


def glb_json(path: pathlib.Path) -> dict:
    """The JSON chunk of a .glb (a reference independent of Sinew's importer)."""
    data = path.read_bytes()
    magic, _version, _length = struct.unpack_from("<4sII", data, 0)
    assert magic == b"glTF"
    clen, ctype = struct.unpack_from("<II", data, 12)
    assert ctype == 0x4E4F534A
    return json.loads(data[20 : 20 + clen])
