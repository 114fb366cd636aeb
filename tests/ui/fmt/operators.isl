// Mixed spellings: kept as written by default, unified by --ascii / --unicode.
set a = x ≤ 1 m and y >= 2 m ∧ ¬(p or q) ∨ r minus s ∖ t → u implies v;
set b = theta in [0, π] ∧ (x, y) ∈ box([0, 1] m, [0, 1] m);
set c = always[0 s, 1 s] (p U[0 s, 2 s] q) and □ ◇ r and eventually not p;
const k = 2 · x * 3;
set lane(width: length = 1 m,≥ 0 ,   <= 3 m) = y ≤ width;
model m(k: speed = 1 m/s, > 0) { state x: length; x' = k; }
