// A word directly after a number is read as a unit.
set fast = v >= 50 kmh;
