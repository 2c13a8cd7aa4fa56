"""The package: cheap import, the notebook API, Hydra-free task configs, declared dependencies and package data."""

import ast
import subprocess
import sys
from fnmatch import fnmatch
from pathlib import Path

import numpy as np
import pytest

tomllib = pytest.importorskip("tomllib")  # Python 3.11+

ROOT = Path(__file__).resolve().parent.parent
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())
# import name -> distribution name, for the third-party modules the code imports
DIST = {"mujoco": "mujoco", "mujoco_warp": "mujoco-warp", "warp": "warp-lang", "torch": "torch", "rsl_rl": "rsl-rl-lib",
        "tensordict": "tensordict", "hydra": "hydra-core", "omegaconf": "omegaconf", "numpy": "numpy",
        "matplotlib": "matplotlib", "yaml": "pyyaml", "imageio": "imageio", "onnx": "onnx", "onnxruntime": "onnxruntime",
        "tensorboard": "tensorboard", "wandb": "wandb", "pytest": "pytest"}


def test_import_standup_is_cheap():
    code = ("import sys, standup; heavy = [m for m in ('torch', 'mujoco', 'numpy', 'warp', 'hydra') if m in sys.modules];"
            " assert not heavy, heavy; assert callable(standup.make_env) and callable(standup.load_policy)")
    subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True, timeout=60)


def test_tasks_live_under_standup_and_build_without_hydra():
    from omegaconf import OmegaConf

    from standup import tasks
    from standup.jobs.train import to_task

    assert Path(tasks.__file__).resolve() == ROOT / "tasks" / "__init__.py"  # the repository's tasks/ folder
    for name in tasks.TASKS:
        cfg = OmegaConf.structured(tasks.make_task(name))
        assert "${" not in OmegaConf.to_yaml(cfg), name  # nothing left for Hydra to interpolate
        assert to_task(cfg).env.motion == "default"


def third_party_imports() -> set[str]:
    found = set()
    for folder in ("standup", "tasks", "tools"):
        for f in (ROOT / folder).rglob("*.py"):
            for node in ast.walk(ast.parse(f.read_text())):
                if isinstance(node, ast.Import):
                    found |= {a.name.split(".")[0] for a in node.names}
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    found.add(node.module.split(".")[0])
    local = {"standup", "tasks", "run_summary"} | set(sys.stdlib_module_names)
    return found - local


def test_every_import_is_declared():
    project = PYPROJECT["project"]
    declared = {d.split("=")[0].split(">")[0].split("<")[0].split("[")[0].strip() for d in project["dependencies"]}
    extras = {d.split("=")[0].split(">")[0].strip() for deps in project["optional-dependencies"].values() for d in deps}
    imports = third_party_imports()
    unknown = imports - set(DIST)
    assert not unknown, f"imports with no known distribution: {unknown} (add them to DIST and pyproject.toml)"
    missing = {DIST[m] for m in imports} - declared - extras
    assert not missing, f"imported but not declared in pyproject.toml: {missing}"
    opt = project["optional-dependencies"]
    assert {"onnx", "onnxruntime"} <= {d.split("=")[0] for d in opt["export"]} <= {d.split("=")[0] for d in opt["test"]}
    assert {"imageio", "imageio-ffmpeg"} <= set(opt["video"]) and opt["wandb"] == ["wandb"]
    assert not {"wandb", "imageio", "onnx", "onnxruntime"} & declared  # optional, not for everyone
    assert set(project["scripts"]) == {"standup-train", "standup-play", "standup-export", "standup-sim2sim"}
    assert project["license"] == "Apache-2.0" and "Apache License" in (ROOT / "LICENSE").read_text()[:200]
    assert "Version 2.0, January 2004" in (ROOT / "LICENSE").read_text()


def test_package_data_covers_what_the_tools_read():
    from standup.jobs.train import SHIPPED_HARD

    st = PYPROJECT["tool"]["setuptools"]
    dirs, data = st["package-dir"], st["package-data"]
    assert "tasks" not in st["packages"] and dirs["standup.tasks"] == "tasks"

    def shipped(rel: str) -> bool:
        folder, name = rel.rsplit("/", 1)
        for pkg, patterns in data.items():
            top = pkg.split(".")[1]  # standup.<top>[.sub...]
            base = Path(dirs[f"standup.{top}"], *pkg.split(".")[2:]).as_posix()
            if base == folder and any(fnmatch(name, p) for p in patterns):
                return pkg in st["packages"]
        return False

    needed = ["assets/g1/g1.xml", "conf/config.yaml",
              "motions/default_standup.csv", "motions/roll_standup.csv", "policies/g1_soft_default.pt",
              "policies/g1_soft_default.yaml", "policies/g1_hard_default.pt", "policies/g1_hard_default.yaml",
              *[f"policies/exported/{n}/policy.{e}" for n in ("g1_soft_default", "g1_hard_default")
                for e in ("onnx", "pt", "json")],
              "policies/g1_robust_default.pt", "policies/g1_robust_default.yaml",
              *[f"policies/exported/g1_robust_default/policy.{e}" for e in ("onnx", "pt", "json")],
              *[f"policies/{n}" for name in SHIPPED_HARD.values()
                for n in (name, Path(name).with_suffix(".yaml").name)]]  # init_checkpoint=auto
    for rel in needed:
        assert (ROOT / rel).is_file() and shipped(rel), rel
    assert not shipped("policies/bones_bal_rsi_g1_soft.pt") and not shipped("policies/results/table.md")


def test_make_env_and_load_policy():
    import standup

    env = standup.make_env("g1_hard", num_envs=2, device="cpu", floor="soft", **{"rewards.pose.weight": 3.0})
    assert env.cfg.floor.name == "soft" and env.cfg.rewards["pose"].weight == 3.0 and env.num_envs == 2
    policy = standup.load_policy(ROOT / "policies" / "g1_soft_default.pt")
    obs = env.get_observations()
    a = policy(obs)
    assert a.shape == (2, 29)
    onnx_policy = standup.load_policy(ROOT / "policies" / "exported" / "g1_soft_default")
    np.testing.assert_allclose(onnx_policy(obs["policy"][0].numpy()), a[0].numpy(), atol=1e-5)
    obs, _, _, _ = env.step(a)
    assert np.allclose(obs["policy"][:, -29:].numpy(), a.clamp(-1, 1).numpy())  # last_action = the action applied
    with pytest.raises(KeyError, match="not an env config key"):
        standup.make_env("g1_hard", device="cpu", flor="soft")
