"""First estimates of the pre-impact speeds from linear momentum (paper Section 3, Step 3)."""
