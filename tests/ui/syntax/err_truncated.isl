vehicle V1: bicycle5d {
    entry entry3 depart within 2.2 s of
