"""skyeye_ros.bag and skyeye_ros.convert never import rclpy (DESIGN.md section 2)."""

import subprocess
import sys


def test_bag_and_convert_leave_rclpy_out():
    code = (
        "import sys\n"
        "import skyeye_ros.bag, skyeye_ros.convert, skyeye_ros.bag.info, skyeye_ros.bag.tf\n"
        "from skyeye_ros.commands import info\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
        "('rclpy', 'rosidl_runtime_py', 'sensor_msgs', 'nav_msgs', 'geometry_msgs', 'std_msgs', 'tf2_msgs'))\n"
        "print(','.join(bad))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == ""
