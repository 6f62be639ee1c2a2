"""benchmarks/paper_tables.py: the Table 2 run lengths (paper protocol, capped) and the --dry-run plan."""

import importlib
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module")
def pt():
    sys.path.insert(0, str(REPO / "benchmarks"))
    return importlib.import_module("paper_tables")


def test_subset_and_steps_follow_the_paper_protocol_capped_at_the_budget(pt):
    per_scene = [300, 300, 300, 300]
    assert pt.subset_frames(per_scene, 0.1) == 4  # max(1, round(0.3)) per scene
    assert pt.subset_frames(per_scene, 1.0) == 12
    assert pt.subset_frames(per_scene, 100.0) == 1200
    a = pt.parse_args(["--budget", "1000", "--min-steps", "20"])
    assert pt.run_steps(a, 0.1, per_scene, 2) == (600, 600)  # 300 epochs x 2 batches
    assert pt.run_steps(a, 10.0, per_scene, 2) == (1000, 3000)  # 50 epochs x 60 batches, capped
    assert pt.run_steps(a, 100.0, per_scene, 2) == (1000, 12000)
    capped = pt.parse_args(["--budget", "1000", "--table2-cap", "400"])
    assert pt.run_steps(capped, 0.1, per_scene, 2) == (400, 600) and pt.run_steps(capped, 100.0, per_scene, 2)[0] == 1000
    small = pt.parse_args(["--budget", "1000", "--min-steps", "50"])
    assert pt.run_steps(small, 0.1, [10], 2) == (300, 300)


def test_plan_has_the_table_runs_and_no_bev_gt_in_the_skyeye_chain(pt):
    a = pt.parse_args(["--tables", "1,2", "--train", "/x/train"])
    runs = pt.plan_runs(a, 2, [300] * 4, ["/w/train_nogt"])
    assert {"implicit", "supervised_100", "skyeye_100", "skyeye_noimpl_100", "skyeye_1", "skyeye_noimpl_1",
            "supervised_1", "supervised_0.1"} <= set(runs)
    assert len(runs) == 1 + 3 * 5  # implicit + 3 models x 5 fractions (100 % shared with Table 1)
    for name, r in runs.items():
        if name.startswith("skyeye") or name == "implicit":
            assert r["dirs"] == ["/w/train_nogt"]  # the view without bev_gt/ and depth_gt/
        else:
            assert r["dirs"] == ["/x/train"] and r["labels"] == "gt"
    assert runs["skyeye_1"]["init"] == "implicit" and runs["skyeye_noimpl_1"]["init"] is None
    assert set(pt.plan_runs(pt.parse_args(["--tables", "1"]), 2, [300], ["/v"])) == {"implicit", "supervised_100", "skyeye_100"}


def test_bad_arguments_are_refused(pt):
    with pytest.raises(SystemExit):
        pt.parse_args(["--tables", "3"])
    with pytest.raises(SystemExit):
        pt.parse_args(["--plabel-depth", "pred"])  # needs --depth-checkpoint
    with pytest.raises(SystemExit):
        pt.parse_args(["--percents", "0,10"])


def test_dry_run_prints_the_plan_and_writes_nothing(pt, tmp_path, capsys):
    import numpy as np

    from skyeye_core.data import ArrayFrame, write_extract
    from skyeye_core.geometry import R_BASE_CAM_OPTICAL, GridSpec, make_K, make_T

    grid = GridSpec(x_min_m=-4.0, y_min_m=-2.0, z_min_m=0.0, voxel_m=1.0, num_x=8, num_y=4, num_z=8, bev_subdiv=1)
    frames = [ArrayFrame(i * 10**8, make_T(np.eye(3), [0, 0, i]), np.zeros((32, 64, 3), np.uint8),
                         np.zeros((32, 64), np.uint8), bev_gt=np.zeros((8, 8), np.uint8)) for i in range(4)]
    ex = write_extract(tmp_path / "ex", make_K(50, 50, 32, 16), make_T(R_BASE_CAM_OPTICAL, [0, 0, 1.5]), frames, grid=grid)
    work = tmp_path / "work"
    assert pt.main(["--dry-run", "--tables", "1", "--train", str(ex), "--test", str(ex), "--work", str(work),
                    "--results", str(tmp_path / "r.json"), "--budget", "7"]) == 0
    out = capsys.readouterr().out
    assert "implicit" in out and "skyeye_100" in out and "--labels gt" in out and "estimated wall time" in out
    assert not work.exists() and not (tmp_path / "r.json").exists()


def test_models_readme_section_is_replaced_and_other_entries_kept(pt, tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("# Shipped models\n\n## Depth model\n\nkeep me\n")
    pt.update_models_readme(readme, "## BEV models\n\nfirst\n")
    pt.update_models_readme(readme, "## BEV models\n\nsecond\n")
    text = readme.read_text()
    assert "keep me" in text and "second" in text and "first" not in text
    assert text.count(pt.BEGIN) == 1 and text.count(pt.END) == 1
