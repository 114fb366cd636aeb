// A module of shared sets, imported with `use "modules/lanes.isl";`.
set left_half = x <= 0 m;
set right_half = x >= 0 m;
