set a = x <= 3 m
set b = y >= 2 m;
