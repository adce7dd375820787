"""Model files (URDF/SDF) of the arm, gripper, table and scene objects.

Drake resolves ``package://sdp_drake_models/...`` through ``package.xml`` in this folder.
"""

from pathlib import Path

MODELS_DIR: Path = Path(__file__).resolve().parent
PACKAGE_NAME = "sdp_drake_models"
ARM_URDF: Path = MODELS_DIR / "arm" / "ur5e_gripper.urdf"
