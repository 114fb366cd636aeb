// Four broken declarations and three good ones: every broken one gets its own error, once.
set ok1 = x <= 3 m;
set a = x <= 3 m
set b = y >= 2 m;
set c = x in [0, 1;
set ok2 = y >= 0 m;
vehicle V: m(k = 1 m) {
    spec eventually a && b;
}
clearance 0.1 m m m;
set ok3 = x >= 0 m;
