"""Identification of the traction chains from calibration runs (DESIGN §5, issue 4)."""
