// LTL's one-letter `F` and `G` are reported with the spelling to use, and parsing goes on.
// expect: E0107
vehicle A: car {
    entry band;
    exit goal;
    spec F goal and G not conflict(higher);
    spec F[0 s, 5 s] goal and G [1 s, 2 s] band and G always band;
}
// A set may be called `F` or `G`: these are names, not operators.
set F = x >= 1 m;
set G(w: length = 1 m) = x <= w;
set both = F and G or not F implies G;
set call = G(2 m) and F in [0, 1];
