set a = x <= ;
