use "modules/with_vehicle.isl";
