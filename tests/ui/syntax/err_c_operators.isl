// C-style operators are reported, and parsing goes on.
set a = x <= 3 m && y >= 1 m;
set b = a || !a;
set c = a -> b;
