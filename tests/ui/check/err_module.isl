use std::models::bicycle;
use std::vehicles::dubins3d;
use "modules/missing.isl";
