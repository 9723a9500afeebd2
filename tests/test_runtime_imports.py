"""What agents and Robotarium packages import stays free of torch."""

import subprocess
import sys

import pytest


@pytest.mark.parametrize("module", ["controllers.numpy_runtime", "controllers.three_rounds", "controllers.robot_runtime",
                                    "bus.impairment.receiver", "agents.agent"])
def test_importing_the_robot_side_does_not_import_torch(module):
    code = f"import sys, {module}; heavy = [m for m in ('torch', 'vmas') if m in sys.modules]; print(heavy); sys.exit(bool(heavy))"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, f"{module} pulled in {result.stdout.strip()} {result.stderr}"


def test_numpy_runtime_imports_only_numpy_and_the_standard_library():
    import ast
    from pathlib import Path

    import controllers.numpy_runtime as runtime

    tree = ast.parse(Path(runtime.__file__).read_text())
    imported = {alias.name.split(".")[0] for node in ast.walk(tree) if isinstance(node, ast.Import) for alias in node.names}
    imported |= {node.module.split(".")[0] for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.module}
    outside = imported - {"numpy", "json", "dataclasses", "pathlib", "typing", "__future__"}
    assert not outside, f"the numpy runtime must be copyable as it is; it imports {sorted(outside)}"


def test_numpy_runtime_layout_constants_equal_the_shared_ones():
    import controllers.architecture as architecture
    import controllers.dynamics as dynamics
    import controllers.numpy_runtime as runtime

    assert (runtime.POSITION_DIM, runtime.PHYSICAL_DIM) == (dynamics.POSITION_DIM, dynamics.PHYSICAL_DIM)
    assert (runtime.STATE_BASE_DIM, runtime.ACTION_DIM) == (architecture.STATE_BASE_DIM, architecture.ACTION_DIM)
