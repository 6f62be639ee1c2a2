"""Sub-commands of the skyeye CLI, one module each (see skyeye_ros.cli)."""
