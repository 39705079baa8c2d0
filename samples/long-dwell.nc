%
(long-dwell.nc: a cut, a minute's dwell, a cut the other way, half a minute's dwell, a slow)
(cut: through each dwell the drives hold the torque the stop left, their integrators)
(charging with the fraction of a micron the axis stands off its command)
G21 G90 G17 G94
G0 X0 Y0 Z5
G1 Z-1 F300
G1 X20 Y10 F1200
G4 P60
G1 X35 Y-5
G4 P30
G1 X10 Y0 F600
G0 Z5
M30
%
