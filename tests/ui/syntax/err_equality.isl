set point = x == 1 m;
