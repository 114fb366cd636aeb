set a = x <= 3 m;
/* this comment never ends
set b = y >= 1 m;
