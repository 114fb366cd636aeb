// A file that does not parse is never formatted.
set a = b && c;
set b = ;
