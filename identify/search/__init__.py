"""The paper's point search (Table 1) and its mass-property sensitivity study (Section 5)."""
