// Redundant parentheses the user wrote around operators are kept; others are added only
// where precedence needs them, and around a quantity with a unit after `*`, `/` or at `^`.
const a = ((1 + 2)) * 3 - (4 - 5) - 6 / (7 * 8) / 9;
const b = -(2 m)^2 + (-x)^2 + -x^2 + x^(-2) + x^y^z + (x^y)^z + x / (2 s) + (pi / 5) rad;
set c = (a and b) or (c and d) and not (e or f);
set d = a implies (b implies c) and (a implies b) implies c;
set e = (a until b) until c until (d until e);
set f = eventually (a and b) and always ((c)) and not not g;
set g = a minus (b minus c) minus d;
