"""robot.model=menagerie: the loader path, on a Menagerie-format go2.xml written here.

Menagerie itself is downloaded at run time and this machine is offline, so the test writes a
go2.xml with Menagerie's structure and names (our primitive model, Menagerie's damping of 2, no
sensors, its own motors) under a temporary MENAGERIE_ROOT, exactly where an offline copy would be.
"""

from __future__ import annotations

import pytest

from talk2escape.config import RunConfig
from talk2escape.robot import go2
from talk2escape.sim.go2_model import build_builtin
from talk2escape.sim.scene import build_scene


def _write_menagerie_like(root):
    spec = build_builtin(RunConfig().robot.model_copy(update={"joint_damping": 2.0}))
    for s in list(spec.sensors):
        spec.delete(s)
    for site in list(spec.sites):
        if site.name.endswith(("_touch", "_foot")):
            spec.delete(site)
    d = root / "unitree_go2"
    d.mkdir(parents=True)
    (d / "go2.xml").write_text(spec.to_xml())


def test_menagerie_model_is_retuned_and_gets_the_payload(tmp_path, monkeypatch):
    _write_menagerie_like(tmp_path)
    monkeypatch.setenv("MENAGERIE_ROOT", str(tmp_path))
    cfg = RunConfig().with_overrides({"robot.model": "menagerie"})
    m = build_scene(cfg).model
    dof = m.joint("FL_thigh_joint").dofadr[0]
    assert m.dof_damping[dof] == pytest.approx(cfg.robot.joint_damping)  # not Menagerie's 2
    assert [m.actuator(i).name for i in range(12)] == list(go2.MOTOR_NAMES)
    assert m.camera("rgbd").id >= 0 and m.joint("servo_yaw").id >= 0
    names = {m.sensor(i).name for i in range(m.nsensor)}
    assert {"imu_quat", "imu_gyro", "imu_accel", "FR_touch", "RL_touch", "servo_pos"} <= names
    assert m.body_subtreemass[m.body("base").id] == pytest.approx(15.206 + 0.166, rel=0.01)


def test_menagerie_unavailable_gives_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setenv("MENAGERIE_ROOT", str(tmp_path / "nothing-here"))
    monkeypatch.setenv("MENAGERIE_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("MENAGERIE_BASE_URL", "http://127.0.0.1:9/")  # refused at once, never the internet
    cfg = RunConfig().with_overrides({"robot.model": "menagerie"})
    with pytest.raises(FileNotFoundError, match="MENAGERIE_ROOT"):
        build_scene(cfg)
