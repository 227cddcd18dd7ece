"""The analysis steps: where the gap lies (localise), which effect explains it (attribution), how far it shrinks (gap_shrinkage), the facts mode (facts) and the validation on twins."""
