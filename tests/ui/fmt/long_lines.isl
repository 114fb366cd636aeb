model wide_model_with_many_parameters(first_parameter: length [m] = 1 m, second_parameter: speed [m/s] = 2 m/s, third: time = 3 s) {
    state x: length [m];
}
set a_very_long_set_name = first_condition_name and second_condition_name or third_condition_name and fourth_condition_name;
set implications = first_condition_name implies second_condition_name implies third_condition_name implies fourth;
set untils = first_condition_name until[0 s, 1 s] second_condition_name until third_condition_name until fourth;
vehicle V: wide_model_with_many_parameters(first_parameter = 2 m) {
    spec eventually exit_number_two and always (east_arm_westbound or stem_southbound or crossing) and always not conflict(higher);
}
