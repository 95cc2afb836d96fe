"""Studies over many runs: the robustness study, as-built perturbation and calibration."""
