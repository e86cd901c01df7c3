"""The arm: its geometry and kinematics (float), the paths it moves along, backing off and lifting."""
