"""Export the composed scene as a standalone MJCF folder that plain MuJoCo loads."""

from __future__ import annotations

from pathlib import Path

import mujoco

from talk2escape.config import RunConfig
from talk2escape.sim.scene import build_spec


def export_scene(cfg: RunConfig, out_dir: str | Path) -> Path:
    """Write ``scene.xml`` (+ assets beside it) and the run configuration; return the XML path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    spec, _, _ = build_spec(cfg)
    spec.compile()  # resolves defaults, validates
    xml = spec.to_xml()
    # Any file-based assets (meshes from Menagerie) are copied beside the XML.
    for name, data in (spec.assets or {}).items():
        (out / name).write_bytes(data if isinstance(data, bytes) else bytes(data))
    for mesh in spec.meshes:
        if mesh.file:
            src = Path(spec.modelfiledir or "") / (spec.meshdir or "") / mesh.file
            if src.exists():
                (out / Path(mesh.file).name).write_bytes(src.read_bytes())
    if spec.meshes:
        xml = xml.replace(f'meshdir="{spec.meshdir}"', 'meshdir="."') if spec.meshdir else xml
    path = out / "scene.xml"
    path.write_text(xml)
    cfg.save(out)
    # Prove it loads in plain MuJoCo before telling anyone it does.
    mujoco.MjModel.from_xml_path(str(path))
    return path
