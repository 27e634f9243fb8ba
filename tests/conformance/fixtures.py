"""Fixtures of the glTF conformance suite (imported by its tests; not a conftest.py, whose module
name would shadow tests/conftest.py for `from conftest import ...`): each case written once per session into its own
folder and loaded once through baker.scene.load_geometry (what it raised, if it raised)."""

from __future__ import annotations

import pytest
from cases import CASES, Case


class Loaded:
    def __init__(self, case: Case, result=None, error: BaseException | None = None):
        self.case, self.error = case, error
        self.meshes, self.materials, self.lights = result if result is not None else ([], [], [])


@pytest.fixture(scope="session")
def conformance_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("gltf_conformance")


@pytest.fixture(scope="session")
def load_case(conformance_dir):
    """name -> Loaded (cached): the case written by its writer, then loaded by our loader."""
    from baker.scene import load_geometry

    cache: dict[str, Loaded] = {}

    def get(name: str) -> Loaded:
        if name not in cache:
            folder = conformance_dir / name
            folder.mkdir()
            case = CASES[name](folder)
            try:
                cache[name] = Loaded(case, load_geometry(case.path))
            except Exception as e:  # reported by each test that needs the arrays
                cache[name] = Loaded(case, error=e)
        return cache[name]

    return get
