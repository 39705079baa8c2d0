%
(alternate.nc: X and Y moving in turn, each axis standing while the other moves and)
(taking off again in either direction)
G21 G90 G17 G94
G0 X0 Y0 Z0
G1 X5 F600
G1 Y5
G1 X0
G1 Y0
G1 X-5 F300
G1 Y-5
G1 X0
G1 Y0
M30
%
