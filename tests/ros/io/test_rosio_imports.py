"""No module outside skyeye_ros/node/ needs rclpy (DESIGN.md section 2): every module of skyeye_core and
skyeye_ros, found by walking the packages, imports with rclpy and the ROS message packages made
unimportable; skyeye_ros.bag and skyeye_ros.convert do not even load them when they are there."""

import subprocess
import sys

ROS_PACKAGES = ("rclpy", "rosidl_runtime_py", "rosidl_parser", "sensor_msgs", "nav_msgs", "geometry_msgs",
                "std_msgs", "tf2_msgs", "diagnostic_msgs", "builtin_interfaces", "rcl_interfaces", "lifecycle_msgs")

WALK_WITHOUT_ROS = f"""
import importlib, importlib.abc, pkgutil, sys

BLOCKED = {ROS_PACKAGES!r}

class NoRos(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ModuleNotFoundError(f"No module named {{name!r}} (blocked by the test)", name=name)
        return None

sys.meta_path.insert(0, NoRos())
import skyeye_core, skyeye_ros
names, failed = [], []
for pkg in (skyeye_core, skyeye_ros):
    for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
        if info.name == "skyeye_ros.node" or info.name.startswith("skyeye_ros.node."):
            continue
        names.append(info.name)
        try:
            importlib.import_module(info.name)
        except Exception as exc:
            failed.append(f"{{info.name}}: {{type(exc).__name__}}: {{exc}}")
try:  # the blocker works: the node itself needs rclpy
    importlib.import_module("skyeye_ros.node.bev_node")
    print("node-imported")
except ModuleNotFoundError:
    pass
print(len(names))
print("\\n".join(failed))
"""


def test_every_module_outside_node_imports_without_rclpy():
    r = subprocess.run([sys.executable, "-c", WALK_WITHOUT_ROS], capture_output=True, text=True, timeout=240)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "node-imported" not in r.stdout
    count, *failed = r.stdout.strip().split("\n")
    assert int(count) > 60  # the walk found the whole tree (about 100 modules), not an empty package
    assert [f for f in failed if f] == []


def test_bag_and_convert_leave_rclpy_out():
    code = (
        "import sys\n"
        "import skyeye_ros.bag, skyeye_ros.convert, skyeye_ros.bag.info, skyeye_ros.bag.tf, skyeye_ros.bag.salvage\n"
        "from skyeye_ros.commands import info\n"
        f"bad = sorted(m for m in sys.modules if m.split('.')[0] in {ROS_PACKAGES!r})\n"
        "print(','.join(bad))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == ""
