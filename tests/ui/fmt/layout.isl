model car(len:length[m]=2 m,top:speed=50 km/h){state x:length[m];state theta:angle periodic;state v:m/s;input a:acceleration[m/s^2]in[-2,2]m/s^2;disturbance w:speed in[-0.1 m/s,0.1 m/s];x'=v*cos(theta)+w;theta'=v/len*tan(0.1);v'=a;position(x,x);}
grid car{x:[-10,10]m/21;theta:[-pi,pi)/16;v:[0,20]m/s/5;}
horizon 10 s every 0.5 s; clearance 30 cm; const north=90 deg;
set lane(dir:angle=0 deg)=theta in[dir-pi/8,dir+pi/8];
set plane=2*x-3*v*(1 s)<=1 m;
set shapes=(x,v)in box([0,1]m,[0,1]m/s)or(x,v)in disk((0 m,0 m/s),1 m)or(x,x)in polygon((0,0)m,(1,0)m,(0,1)m);
priority A>B;
vehicle A:car(len=2.5 m){entry lane depart within 2.2 s of earliest(min 5 samples);exit lane(north)arrive in[1 s,9 s];spec eventually[0 s,5 s]lane and(lane until[0 s,3 s]plane)and always not conflict(higher);}
vehicle B:car{entry lane;exit lane;spec ◇lane∧□[0 s,1 s]plane∧(lane U plane)∧□¬conflict(A);}
