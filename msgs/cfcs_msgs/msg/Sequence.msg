# One SLGA individual: a sequence of rule indices and its fitness F = gamma * N_m + sum of strengths.
uint32[] rules
float64 fitness
uint32 matches            # N_m: occurrences in the observed sequence of activated rules
