// Carets after multi-byte operators stay on the right column.
set a = ¬ b ∧ c ∨ □ d ∈ [0, 1] m ; ;
