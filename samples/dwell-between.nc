%
(dwell-between.nc: two cuts with a long dwell and a standstill between them: the drives)
(hold their torque through it and the second cut starts from the state the first left)
G21 G90 G17 G94
G0 X0 Y0 Z0
G1 X20 F1200
G4 P2
G1 X0 Y5
G4 P0.5
G1 X20
M30
%
